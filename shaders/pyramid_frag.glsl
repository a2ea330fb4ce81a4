/* One level of the depth/thickness pyramid: binomial [1 3 3 1] x [1 3 3 1], stride 2, over
 * the front layer of the footprint only (twin: downsample). The front layer is every covered
 * tap within the nearest covered tap's thickness (a face: solid), and at least LAYER_TEXELS
 * source texels, behind it (a rough surface of small spheres keeps its coverage); what lies further
 * back is hidden at this level, so a sheet in front of a wall neither takes the wall's depth
 * nor its solid thickness (no halo on the wall behind it), while a floor seen at a grazing
 * angle keeps its whole footprint (an unbiased, planar depth).
 * The coverage counts hidden taps too, up to the depth the far shells test this level's
 * occluders over: geometry just behind the front layer is no hole, it still blocks light
 * (counting it as one made coarse levels see through clumps of small spheres, the more the
 * lower the resolution), while a wall far behind a sparse sheet stays out (no halo).
 * Output (z, coverage, the front layer's thickness, 0). From level 0 (FROM_GBUFFER) the
 * thickness comes from the G-buffer's attachment, where a face (SURFACE_MARK) is solid. */
/* Tap k (0..15) of output texel o: false outside the source; else its texel and thickness. */
bool tap(ivec2 o, int k, ivec2 ssz, out vec4 g, out float th)
{
  ivec2 t = 2 * o - 1 + ivec2(k & 3, k >> 2);
  g = vec4(0.0);
  th = 0.0;
  if (t.x < 0 || t.y < 0 || t.x >= ssz.x || t.y >= ssz.y) {
    return false;
  }
  g = texelFetch(src, t, 0);
#ifdef FROM_GBUFFER
  th = texelFetch(src_thick, t, 0).x;
  th = (th < 0.0) ? SURFACE_THICKNESS * frame.scene.y : th;
#else
  th = g.z;
#endif
  return true;
}

void main()
{
  ivec2 o = ivec2(gl_FragCoord.xy);
  ivec2 ssz = textureSize(src, 0);
  const float taps[4] = float[4](1.0, 3.0, 3.0, 1.0);
  float texel = frame.size.x / float(ssz.x); /* a source texel, in level-0 pixels */
  float zmin = DEPTH_START, tol = 0.0;
  /* the 16 taps are fetched once and read by both loops */
  vec4 g[16];
  float th[16];
  bool in_src[16];
  for (int k = 0; k < 16; k++) {
    in_src[k] = tap(o, k, ssz, g[k], th[k]);
    if (in_src[k] && g[k].y > 0.0 && g[k].x < zmin) {
      zmin = g[k].x;
      float ppu = pixels_per_unit(g[k].x);
      tol = max(th[k], LAYER_TEXELS * texel / ppu);
    }
  }
  /* hidden taps count as coverage within the depth the far shells test this level's occluders
   * over: thickness x the level's shell width (reference.downsample) */
  int l_out = int(round(log2(texel))) + 1;
  float hidden = max(tol, frame.ao.w * (shell_radius(l_out, 0.0) - shell_radius(l_out - 1, 0.0)));
  float wsum = 0.0, csum = 0.0, zsum = 0.0, tsum = 0.0, call = 0.0;
  for (int k = 0; k < 16; k++) {
    if (!in_src[k]) {
      continue;
    }
    float wt = taps[k & 3] * taps[k >> 2];
    float cc = (g[k].y > 0.0 && g[k].x <= zmin + tol) ? g[k].y * wt : 0.0;
    call += (g[k].y > 0.0 && g[k].x <= zmin + hidden) ? g[k].y * wt : 0.0;
    wsum += wt;
    csum += cc;
    zsum += cc * g[k].x;
    tsum += cc * th[k];
  }
  out_geo = (csum > 0.0) ? vec4(zsum / csum, call / wsum, tsum / csum, 0.0) : vec4(0.0);
}
