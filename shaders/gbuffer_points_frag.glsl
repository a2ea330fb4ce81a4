/* Ray-cast the sphere behind this fragment: exact depth and normal.
 * m is a point of the pixel's eye ray relative to the centre, of the size of r: the ray's
 * meeting with the quad (interpolated, instanced quads) or (SPRITE) with the plane z = c.z,
 * (gl_FragCoord - the centre's pixel) * v_pixel.zw: at depth k = -c.z the eye rays through
 * two pixels are k * 2 / (size * P[0][0], size * P[1][1]) apart per pixel (orthographic: 2 /
 * (size * P)), a linear map, so m is exact without a division.
 * Everything is relative to the centre (p, m are of the size of r), so small spheres far
 * from the eye keep their precision. */

#ifdef CONTACT
/* The point's contact visibility V(n) = exp(c0 + c1.n + b (a.n)^2) at world normal n (twin:
 * contact.visibility) */
float contact_at(vec3 n)
{
  float an = dot(v_contact_b.yzw, n);
  float g = v_contact_a.x + dot(v_contact_a.yzw, n) + v_contact_b.x * an * an;
  return clamp(exp(min(g, 0.0)), 0.0, 1.0);
}
#endif

void main()
{
  vec3 c = v_sphere.xyz;
  float r = v_sphere.w;
#ifdef SPRITE
  /* a sphere the point budget grew (radius_scale) covers more pixels, but its thickness, the
   * depth the far shells take it to fill, stays the point's own diameter */
  float grown = radius_scale;
#else
  float grown = 1.0;
#endif
#ifdef SPRITE
  vec3 m = vec3((gl_FragCoord.xy - v_pixel.xy) * v_pixel.zw, 0.0);
#else
  vec3 m = v_q;
#endif
  vec3 d = is_ortho() ? vec3(0.0, 0.0, -1.0) : normalize(c + m);
  vec3 p = m - dot(m, d) * d; /* closest point of the ray to the centre, minus the centre */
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
  out_color = vec4(v_color, 1.0);
  vec3 n = rel * (1.0 / r); /* |rel| = r: p is across the ray, h along it */
  out_geo = vec4(z, 1.0, oct_encode(n));
#ifdef CONTACT
  mat3 to_world = transpose(mat3(frame.view));
  float vis = contact_at(to_world * n);
  /* a sphere below a pixel: the pixel shows all of the half the eye sees, so V is the mean
   * over it (SEEN_NORMALS normals, cosine-weighted about the eye), each normal weighed by V
   * itself, the chance that the eye sees that part (twin: contact.seen_visibility) */
  float spread = 1.0 - smoothstep(SEEN_PX_LO, SEEN_PX_HI, r * pixels_per_unit(z));
  if (spread > 0.0) {
    vec3 e = -d; /* towards the eye */
    vec3 t, b;
    tangent_frame(e, t, b);
    float mean = 0.0, wsum = 0.0;
    for (int j = 0; j < SEEN_NORMALS; j++) {
      float u = (float(j) + 0.5) / float(SEEN_NORMALS);
      float st = sqrt(u);
      float phi = 6.283185307179586 * fract(float(j) * GOLDEN);
      float vj = contact_at(to_world * (sqrt(1.0 - u) * e + st * (cos(phi) * t + sin(phi) * b)));
      mean += vj * vj;
      wsum += vj;
    }
    vis = mix(vis, (wsum > 0.0) ? mean / wsum : vis, spread);
  }
  /* the sphere is known exactly: centre = position - r * normal */
  out_thick = vec2(2.0 * r / grown, vis);
#else
  out_thick = vec2(2.0 * r / grown, 1.0); /* V = 1 without the contact term (what the formula gives) */
#endif
}
