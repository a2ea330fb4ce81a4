/* Depth-aware 4x4 box over the kernel-rotation tile (twin: blur). The AO stages write
 * (AO, view depth) with depth BACKGROUND_Z on background, so one RG fetch per tap is all
 * the blur reads, and background neighbours fail the depth test by themselves. */
void main()
{
  ivec2 pix = ivec2(gl_FragCoord.xy);
  ivec2 sz = ivec2(frame.size.xy);
  vec2 own = texelFetch(ao_tex, pix, 0).xy;
  if (own.y >= BACKGROUND_Z) {
    out_ao = vec4(1.0, BACKGROUND_Z, 0.0, 1.0);
    return;
  }
  float ppu = is_ortho() ? frame.clip.w : frame.clip.w / max(own.y, 1e-20);
  float lim = frame.shade.z + 8.0 / max(ppu, 1e-30);
  float acc = 0.0;
  float wsum = 0.0;
  for (int dy = -2; dy < 2; dy++) {
    for (int dx = -2; dx < 2; dx++) {
      ivec2 q = pix + ivec2(dx, dy);
      if (q.x < 0 || q.y < 0 || q.x >= sz.x || q.y >= sz.y) {
        continue;
      }
      vec2 a = texelFetch(ao_tex, q, 0).xy;
      if (abs(a.y - own.y) <= lim) {
        acc += a.x;
        wsum += 1.0;
      }
    }
  }
  out_ao = vec4((wsum > 0.0) ? acc / wsum : own.x, own.y, 0.0, 1.0);
}
