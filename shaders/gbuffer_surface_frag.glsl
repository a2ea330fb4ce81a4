/* Faces of mesh objects, two-sided, into the same G-buffer and the same linear depth. */
void main()
{
  float z = -v_pos.z;
  float near = frame.clip.x;
  float far = frame.clip.y;
  if (z < near || z > far) {
    discard;
  }
  vec3 n = safe_normalize(v_nor, vec3(0.0, 0.0, 1.0));
  vec3 to_eye = is_ortho() ? vec3(0.0, 0.0, 1.0) : -v_pos;
  if (dot(n, to_eye) < 0.0) {
    n = -n;
  }
  gl_FragDepth = (z - near) / (far - near);
  out_color = vec4(v_color.rgb, 1.0);
  out_geo = vec4(z, 1.0, oct_encode(n));
  out_thick = vec2(SURFACE_MARK, 1.0);
}
