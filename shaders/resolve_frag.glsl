/* Anti-aliasing: each image pixel from its AA_FACTOR x AA_FACTOR sub-pixels, so only the
 * image's own size is read back (twin: reference.downsample_passes). Combined and AO are box
 * means (AO is 1 on background, Combined premultiplied: silhouettes blend). Depth and normal
 * are never blended with the background: where at least half the sub-pixels are covered, the
 * nearest covered depth and the renormalised mean of the covered normals; else background. */
void main()
{
  ivec2 base = ivec2(gl_FragCoord.xy) * AA_FACTOR;
  vec4 color = vec4(0.0);
  float ao = 0.0;
  float z_near = BACKGROUND_Z;
  vec3 n_sum = vec3(0.0);
  int covered = 0;
  for (int dy = 0; dy < AA_FACTOR; dy++) {
    for (int dx = 0; dx < AA_FACTOR; dx++) {
      ivec2 q = base + ivec2(dx, dy);
      color += texelFetch(combined_tex, q, 0);
#ifdef USE_AO
      ao += texelFetch(ao_tex, q, 0).x;
#else
      ao += 1.0;
#endif
      vec4 g = texelFetch(geo0, q, 0);
      if (g.y > 0.0) {
        covered++;
        z_near = min(z_near, g.x);
        n_sum += oct_decode(g.zw);
      }
    }
  }
  float count = float(AA_FACTOR * AA_FACTOR);
  out_combined = color / count;
  out_ao = vec4(ao / count, 0.0, 0.0, 0.0);
  if (2 * covered >= AA_FACTOR * AA_FACTOR) {
    out_geo = vec4(z_near, 1.0, oct_encode(safe_normalize(n_sum, vec3(0.0, 0.0, 1.0))));
  }
  else {
    out_geo = vec4(0.0);
  }
}
