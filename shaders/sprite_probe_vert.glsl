/* One point of side probe_size centred on the left edge of a one-row target: the pixels it
 * covers tell the largest point size the GPU draws (shader_lib.sprite_limit). */
void main()
{
  gl_PointSize = probe_size;
  gl_Position = vec4(pos, 0.0, 1.0);
}
