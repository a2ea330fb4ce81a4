/* The normal weight's power: sharp (BLUR_POWER_MAX) on spheres of BLUR_SPHERE_PX pixels'
 * radius and more and on faces, where the crevices between spheres are resolved; soft
 * (BLUR_POWER_MIN) on spheres smaller than BLUR_SOFT_PX pixels, where the filter only removes noise (twin: blur_power). */
float blur_normal_power(float thick, float ppu)
{
  float rho = (thick < 0.0) ? 1e30 : 0.5 * thick * ppu;
  return BLUR_POWER_MIN + (BLUR_POWER_MAX - BLUR_POWER_MIN) * smoothstep(BLUR_SOFT_PX, BLUR_SPHERE_PX, rho);
}

/* Depth- and normal-aware 4x4 filter over the ray tile (twin: blur). The AO stages write the
 * AO alone (one channel); depth and octahedral normal come from the G-buffer, whose background
 * (coverage 0) never counts as a neighbour. Neighbours weigh max(<n_q, n_P>, 0)^power: the dark
 * of a crevice between two spheres does not bleed across it. */
void main()
{
  ivec2 pix = ivec2(gl_FragCoord.xy);
  ivec2 sz = ivec2(frame.size.xy);
  vec4 own = texelFetch(geo0, pix, 0);
  if (own.y <= 0.0) {
    out_ao = vec4(1.0, 0.0, 0.0, 0.0);
    return;
  }
  vec3 n = oct_decode(own.zw);
  float ppu = pixels_per_unit(own.x);
  float power = blur_normal_power(texelFetch(thick0, pix, 0).x, ppu);
  float lim = frame.shade.z + BLUR_GAP_PX / max(ppu, 1e-30);
  float acc = 0.0;
  float wsum = 0.0;
  for (int dy = -2; dy < 2; dy++) {
    for (int dx = -2; dx < 2; dx++) {
      ivec2 q = pix + ivec2(dx, dy);
      if (q.x < 0 || q.y < 0 || q.x >= sz.x || q.y >= sz.y) {
        continue;
      }
      vec4 g = texelFetch(geo0, q, 0);
      if (g.y > 0.0 && abs(g.x - own.x) <= lim) {
        float c = pow(max(dot(oct_decode(g.zw), n), 0.0), power);
        acc += c * texelFetch(ao_tex, q, 0).x;
        wsum += c;
      }
    }
  }
  out_ao = vec4((wsum > 0.0) ? acc / wsum : texelFetch(ao_tex, pix, 0).x, 0.0, 0.0, 0.0);
}
