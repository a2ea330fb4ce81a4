/* Sphere impostors, one instanced quad per point: every point (sprite_limit 0), or only those
 * the point sprites cannot draw (see gbuffer_sprites_vert.glsl).
 * The quad lies in the plane through the sphere centre perpendicular to the eye ray (or
 * to the view axis for orthographic views) and has half-size r*L/sqrt(L^2 - r^2): the
 * cross-section of the sphere's tangent cone, so the quad covers the exact silhouette. */
void main()
{
  int id = first_point + gl_InstanceID; /* a run of chunks: gl_InstanceID counts from 0 */
  ivec2 t = ivec2(id % tex_width, id / tex_width);
  vec4 pr = texelFetch(points_tex, t, 0);
  vec4 col = texelFetch(colors_tex, t, 0);
  /* batch-local position + the batch origin's offset from the frame's origin */
  vec3 c = (frame.view * vec4(pr.xyz + batch_offset, 1.0)).xyz;
  float r = pr.w;
  vec3 e1 = vec3(1.0, 0.0, 0.0);
  vec3 e2 = vec3(0.0, 1.0, 0.0);
  float s = r;
  bool cull = !(r > 0.0);
  if (!is_ortho()) {
    float l2 = dot(c, c);
    /* The eye inside (or on) the sphere: drop it rather than fill the screen. */
    cull = cull || (l2 <= r * r * 1.0001);
    vec3 dir = c * inversesqrt(max(l2, 1e-30));
    vec3 a = (abs(dir.y) < 0.99) ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0);
    e1 = normalize(cross(a, dir));
    e2 = cross(dir, e1);
    s = r * sqrt(l2 / max(l2 - r * r, 1e-30));
  }
  if (sprite_limit > 0.0 && !cull) {
    /* drawn as a point sprite (gbuffer_sprites_vert.glsl) unless it has no finite box or is
     * near the sprites' size limit (drawn by both there: no gap from rounding) */
    vec2 lo, hi;
    if (sphere_pixel_box(c, r, lo, hi)) {
      cull = sprite_side(lo, hi, clamp(0.5 * (lo + hi), vec2(0.0), frame.size.xy)) <= 0.9 * sprite_limit;
    }
  }
  vec3 q = (corner.x * e1 + corner.y * e2) * s;
  v_q = q;
  v_sphere = vec4(c, r);
  v_color = col.rgb;
#ifdef CONTACT
  v_contact_a = texelFetch(contact_a, t, 0);
  v_contact_b = texelFetch(contact_b, t, 0);
#endif
  gl_Position = cull ? vec4(2.0, 2.0, 2.0, 1.0) : frame.proj * vec4(c + q, 1.0);
}
