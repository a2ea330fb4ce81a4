/* Sphere impostors, one point sprite per point (POINTS, attributes from the vertex buffer).
 * The sprite is the square around the sphere's exact pixel bounding box (sphere_pixel_box),
 * its centre moved into the image when the box sticks out (a point whose vertex is outside
 * the clip volume is not drawn), the side grown to match. The fragment shader ray-casts the
 * sphere from gl_FragCoord (see gbuffer_points_frag.glsl). Spheres with no finite box or a
 * side above sprite_limit are left to the instanced quads (gbuffer_points_vert.glsl, drawn
 * only for the chunks where they may occur). radius_scale is 1 but for the chunks the point
 * budget thins (passes.GBufferPass.draw_budget), whose spheres grow to keep the surface closed.
 * With cull_tiles, a sphere whose nearest possible depth lies behind the farthest depth drawn
 * so far in every OCCLUSION_TILE square its box touches (hiz_tex, occlusion_tiles_frag.glsl)
 * is not drawn: none of its fragments could pass the depth test. */
void main()
{
  vec3 c = (frame.view * vec4(pos_r.xyz + batch_offset, 1.0)).xyz;
  float r = pos_r.w * radius_scale;
  vec2 lo, hi;
  bool keep = r > 0.0 && sphere_pixel_box(c, r, lo, hi);
  /* nothing of the box on the image */
  keep = keep && all(lessThan(lo, frame.size.xy)) && all(greaterThan(hi, vec2(0.0)));
  vec2 mid = clamp(0.5 * (lo + hi), vec2(0.0), frame.size.xy);
  float side = sprite_side(lo, hi, mid);
  keep = keep && side <= sprite_limit;
  if (keep && cull_tiles != 0) {
    ivec2 tmax = textureSize(hiz_tex, 0) - 1;
    ivec2 t0 = clamp(ivec2(floor(max(lo, vec2(0.0)) / float(OCCLUSION_TILE))), ivec2(0), tmax);
    ivec2 t1 = clamp(ivec2(floor(hi / float(OCCLUSION_TILE))), ivec2(0), tmax);
    if (all(lessThan(t1 - t0, ivec2(CULL_SPAN)))) { /* larger boxes are drawn */
      float far_z = 0.0;
      for (int y = 0; y < CULL_SPAN; y++) {
        for (int x = 0; x < CULL_SPAN; x++) {
          far_z = max(far_z, texelFetch(hiz_tex, min(t0 + ivec2(x, y), t1), 0).x);
        }
      }
      keep = !(far_z < (-c.z - r) * (1.0 - OCCLUSION_EPS));
    }
  }
  /* the centre's pixel position, from the same linear map the fragment shader inverts */
  mat4 pm = frame.proj;
  vec2 scale = vec2(pm[0][0], pm[1][1]);
  vec2 ndc = is_ortho() ? scale * c.xy + vec2(pm[2][0], pm[2][1]) * c.z + vec2(pm[3][0], pm[3][1]) :
                          scale * (c.xy / -c.z) - vec2(pm[2][0], pm[2][1]);
  /* and the offset of the eye rays per pixel at the centre's depth, in the plane z = c.z */
  vec2 per_pixel = 2.0 * frame.size.zw / scale * (is_ortho() ? 1.0 : -c.z);
  v_pixel = vec4((ndc * 0.5 + 0.5) * frame.size.xy, per_pixel);
  v_sphere = vec4(c, r);
  v_color = col.rgb;
#ifdef CONTACT
  v_contact_a = contact_a;
  v_contact_b = contact_b;
#endif
  gl_PointSize = keep ? side : 1.0;
  gl_Position = keep ? vec4(mid * frame.size.zw * 2.0 - 1.0, 0.0, 1.0) : vec4(2.0, 2.0, 2.0, 1.0);
}
