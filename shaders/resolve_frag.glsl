/* Anti-aliasing: each image pixel from the sub-pixels around it, so only the image's own size
 * is read back (twin: reference.downsample_passes). Two passes of this file: FILM_ROWS filters
 * each row of sub-pixels along x down to the image's columns, the resolve then filters those
 * along y. Combined and AO are weighed by Blender's pixel filter (FILM_W: the FILM_TAPS weights
 * of the sub-pixels from FILM_REACH before a pixel's own to FILM_REACH after them,
 * reference.film_taps: Blackman-Harris of the scene's Filter Size, as Cycles does; 0: a box over
 * the pixel's own sub-pixels); taps outside the image are left out and the rest renormalised,
 * so the image's edge is not darkened (AO is 1 on background, Combined premultiplied:
 * silhouettes blend). Depth and normal are never blended with the background nor filtered
 * across pixels: where at least half of the pixel's own sub-pixels are covered, the nearest
 * covered depth and the renormalised mean of the covered normals; else background. */

/* Combined and AO at output texel o, filtered along this pass's axis (FILM_COLOR and FILM_AO
 * name its inputs). */
void film_filter(ivec2 o, out vec4 color, out float ao)
{
#ifdef FILM_ROWS
  ivec2 axis = ivec2(1, 0);
#else
  ivec2 axis = ivec2(0, 1);
#endif
  ivec2 size = textureSize(FILM_COLOR, 0);
  int n = size.x * axis.x + size.y * axis.y;
  int first = (o.x * axis.x + o.y * axis.y) * AA_FACTOR - FILM_REACH;
  float wsum = 0.0;
  color = vec4(0.0);
  ao = 0.0;
  for (int t = 0; t < FILM_TAPS; t++) {
    int i = first + t;
    if (i >= 0 && i < n) {
      ivec2 q = o * (ivec2(1) - axis) + i * axis;
      color += FILM_W[t] * texelFetch(FILM_COLOR, q, 0);
#ifdef FILM_AO
      ao += FILM_W[t] * texelFetch(FILM_AO, q, 0).x;
#endif
      wsum += FILM_W[t];
    }
  }
  color /= wsum;
#ifdef FILM_AO
  ao /= wsum;
#else
  ao = 1.0;
#endif
}

void main()
{
  ivec2 p = ivec2(gl_FragCoord.xy); /* rows: (image column, sub-pixel row); resolve: the pixel */
  vec4 color;
  float ao;
  film_filter(p, color, ao);
  out_combined = color;
  out_ao = vec4(ao, 0.0, 0.0, 0.0);
#ifndef FILM_ROWS
  ivec2 base = p * AA_FACTOR;
  float z_near = BACKGROUND_Z;
  vec3 n_sum = vec3(0.0);
  int covered = 0;
  for (int dy = 0; dy < AA_FACTOR; dy++) {
    for (int dx = 0; dx < AA_FACTOR; dx++) {
      vec4 g = texelFetch(geo0, base + ivec2(dx, dy), 0);
      if (g.y > 0.0) {
        covered++;
        z_near = min(z_near, g.x);
        n_sum += oct_decode(g.zw);
      }
    }
  }
  if (2 * covered >= AA_FACTOR * AA_FACTOR) {
    out_geo = vec4(z_near, 1.0, oct_encode(safe_normalize(n_sum, vec3(0.0, 0.0, 1.0))));
  }
  else {
    out_geo = vec4(0.0);
  }
#endif
}
