/* The farthest view depth z in each OCCLUSION_TILE x OCCLUSION_TILE block of the G-buffer
 * (BACKGROUND_Z where a pixel is still background): chunks of points whose nearest possible depth lies
 * behind it over their whole rectangle are hidden (passes.GBufferPass.draw_points). */
void main()
{
  ivec2 base = ivec2(gl_FragCoord.xy) * OCCLUSION_TILE;
  ivec2 size = textureSize(geo, 0);
  float far_z = 0.0;
  for (int y = 0; y < OCCLUSION_TILE; y++) {
    for (int x = 0; x < OCCLUSION_TILE; x++) {
      ivec2 p = min(base + ivec2(x, y), size - 1);
      vec4 g = texelFetch(geo, p, 0);
      far_z = max(far_z, (g.y > 0.0) ? g.x : BACKGROUND_Z);
    }
  }
  out_tile = vec4(far_z);
}
