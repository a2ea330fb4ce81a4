void main()
{
  vec4 vp = frame.view * vec4(pos, 1.0);
  v_pos = vp.xyz;
  v_nor = mat3(frame.view) * nor;
  v_color = col;
  gl_Position = frame.proj * vp;
}
