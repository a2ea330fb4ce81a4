/* Ray-cast the sphere behind this fragment: exact depth and normal. q is the point where the
 * pixel's eye ray meets the plane through the centre across the view: interpolated over the
 * instanced quad, or (SPRITE) computed from gl_FragCoord.
 * Everything is relative to the centre (p, q are of the size of r), so small spheres far
 * from the eye keep their precision. */
void main()
{
  vec3 c = v_center;
  float r = v_radius;
#ifdef SPRITE
  /* q from the pixel's offset to the centre's projection: the eye ray through the pixel
   * centre, met with the plane through c perpendicular to c (to the view axis when
   * orthographic), computed from small quantities only: with k = -c.z and D the ray's offset
   * from the centre's ray at depth 1, q = (k D - e c) / (1 + e), e = k (D.c) / (c.c) */
  vec3 dd = vec3(2.0 * (gl_FragCoord.xy - v_px) * frame.size.zw / vec2(frame.proj[0][0], frame.proj[1][1]), 0.0);
  vec3 q = dd;
  if (!is_ortho()) {
    float k = -c.z;
    float e = k * dot(dd, c) / dot(c, c);
    q = (k * dd - e * c) / (1.0 + e);
  }
#else
  vec3 q = v_q;
#endif
  vec3 d = is_ortho() ? vec3(0.0, 0.0, -1.0) : normalize(c + q);
  vec3 p = q - dot(q, d) * d; /* closest point of the ray to the centre, minus the centre */
  float h2 = r * r - dot(p, p);
  if (h2 < 0.0) {
    discard;
  }
  float h = sqrt(h2);
  vec3 rel = p - h * d;
  float z = -(c.z + rel.z);
  float near = frame.clip.x;
  float far = frame.clip.y;
  if (z < near || z > far) {
    discard;
  }
  gl_FragDepth = (z - near) / (far - near);
  out_color = vec4(v_color.rgb, 1.0);
  vec3 n = safe_normalize(rel, vec3(0.0, 0.0, 1.0));
  out_geo = vec4(z, 1.0, oct_encode(n));
  /* contact visibility V(n) = exp(c0 + c1.n + b (a.n)^2), n in world space (twin:
   * contact.visibility); 1 without the contact term */
  vec3 nw = transpose(mat3(frame.view)) * n;
  float an = dot(v_contact_b.yzw, nw);
  float g = v_contact_a.x + dot(v_contact_a.yzw, nw) + v_contact_b.x * an * an;
  /* the sphere is known exactly: centre = position - r * normal */
  out_thick = vec2(2.0 * r, clamp(exp(min(g, 0.0)), 0.0, 1.0));
}
