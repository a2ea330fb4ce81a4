/* Depth-aware 4x4 box over the kernel-rotation tile (twin: blur). */
void main()
{
  ivec2 pix = ivec2(gl_FragCoord.xy);
  ivec2 sz = ivec2(frame.size.xy);
  vec4 g0 = texelFetch(geo0, pix, 0);
  float own = texelFetch(ao_tex, pix, 0).r;
  if (g0.y <= 0.0) {
    out_ao = vec4(1.0);
    return;
  }
  float ppu = is_ortho() ? frame.clip.w : frame.clip.w / max(g0.x, 1e-20);
  float lim = frame.shade.z + 8.0 / max(ppu, 1e-30);
  float acc = 0.0;
  float wsum = 0.0;
  for (int dy = -2; dy < 2; dy++) {
    for (int dx = -2; dx < 2; dx++) {
      ivec2 q = pix + ivec2(dx, dy);
      if (q.x < 0 || q.y < 0 || q.x >= sz.x || q.y >= sz.y) {
        continue;
      }
      vec4 g = texelFetch(geo0, q, 0);
      if (g.y > 0.0 && abs(g.x - g0.x) <= lim) {
        acc += texelFetch(ao_tex, q, 0).r;
        wsum += 1.0;
      }
    }
  }
  out_ao = vec4((wsum > 0.0) ? acc / wsum : own, 0.0, 0.0, 1.0);
}
