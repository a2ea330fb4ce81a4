/* Blinn-Phong with one directional light in view space; Combined = lit colour x AO
 * (paper: "final pixel = lit colour * AO"). */
void main()
{
  ivec2 pix = ivec2(gl_FragCoord.xy);
  vec4 g = texelFetch(geo0, pix, 0);
  if (g.y <= 0.0) {
    out_combined = frame.background;
    return;
  }
#ifdef USE_AO
  float ao = texelFetch(ao_tex, pix, 0).r;
#else
  float ao = 1.0;
#endif
  vec3 n = oct_decode(g.zw);
  vec3 l = frame.light.xyz;
  vec3 v = vec3(0.0, 0.0, 1.0);
  float diffuse = max(dot(n, l), 0.0);
  vec3 h = safe_normalize(l + v, v);
  float spec = (diffuse > 0.0) ? pow(max(dot(n, h), 0.0), 32.0) : 0.0;
  vec3 albedo = texelFetch(color_tex, pix, 0).rgb;
  vec3 lit = albedo * (0.3 + 0.7 * diffuse) + 0.15 * spec;
  vec3 rgb = (frame.shade.x > 0.5) ? vec3(ao) : lit * ao;
  out_combined = vec4(rgb, 1.0);
}
