/* The baseline's sphere from gl_PointCoord: a hemisphere over the sprite's disc, depth written
 * (approximate: the sprite is centred on the projected centre). Same outputs as the G-buffer. */
void main()
{
  vec2 xy = gl_PointCoord * 2.0 - 1.0;
  xy.y = -xy.y;
  float h2 = 1.0 - dot(xy, xy);
  if (h2 < 0.0) {
    discard;
  }
  vec3 n = vec3(xy, sqrt(h2));
  float z = v_center_z - v_radius * n.z;
  gl_FragDepth = (z - frame.clip.x) / (frame.clip.y - frame.clip.x);
  out_color = vec4(v_color.rgb, 1.0);
  out_geo = vec4(z, 1.0, oct_encode(n));
  out_thick = vec2(2.0 * v_radius, 1.0);
}
