/* One level of the depth/normal pyramid: binomial [1 3 3 1] x [1 3 3 1], stride 2,
 * weighted by coverage so background never darkens silhouettes (twin: downsample). */
void main()
{
  ivec2 o = ivec2(gl_FragCoord.xy);
  ivec2 ssz = textureSize(src, 0);
  const float taps[4] = float[4](1.0, 3.0, 3.0, 1.0);
  float wsum = 0.0;
  float csum = 0.0;
  float zsum = 0.0;
  vec3 nsum = vec3(0.0);
  for (int a = 0; a < 4; a++) {
    int sy = 2 * o.y - 1 + a;
    if (sy < 0 || sy >= ssz.y) {
      continue;
    }
    for (int b = 0; b < 4; b++) {
      int sx = 2 * o.x - 1 + b;
      if (sx < 0 || sx >= ssz.x) {
        continue;
      }
      float wt = taps[a] * taps[b];
      vec4 g = texelFetch(src, ivec2(sx, sy), 0);
      float cc = g.y * wt;
      wsum += wt;
      csum += cc;
      zsum += cc * g.x;
      nsum += cc * oct_decode(g.zw);
    }
  }
  if (csum > 0.0) {
    out_geo = vec4(zsum / csum, csum / wsum, oct_encode(safe_normalize(nsum, vec3(0.0, 0.0, 1.0))));
  }
  else {
    out_geo = vec4(0.0);
  }
}
