/* Ray-cast the sphere behind this fragment: exact depth and normal.
 * Everything is relative to the centre (p, q are of the size of r), so small spheres far
 * from the eye keep their precision. */
void main()
{
  vec3 c = v_center;
  float r = v_radius;
  vec3 q = v_q;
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
