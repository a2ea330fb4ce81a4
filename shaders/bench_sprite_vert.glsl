/* benchmarks/scale.py's bare point-sprite baseline, not used for rendering: one POINTS vertex
 * per sphere, gl_PointSize = the sphere's diameter in pixels at its centre's depth. */
void main()
{
  vec3 c = (frame.view * vec4(pos_r.xyz, 1.0)).xyz;
  float z = -c.z;
  v_center_z = z;
  v_radius = pos_r.w;
  v_color = col;
  gl_PointSize = max(2.0 * pos_r.w * pixels_per_unit(z), 1.0);
  gl_Position = (z > frame.clip.x) ? frame.proj * vec4(c, 1.0) : vec4(2.0, 2.0, 2.0, 1.0);
}
