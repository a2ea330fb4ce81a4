/* Crytek SSAO (Mittring 2007): points in a sphere of one world radius around P, projected,
 * compared with the depth buffer; the fraction that lies behind the visible surface is the
 * occlusion (a flat wall reads about 0.5). Range check against far-away occluders. */
void main()
{
  ivec2 pix = ivec2(gl_FragCoord.xy);
  vec4 g0 = texelFetch(geo0, pix, 0);
  if (g0.y <= 0.0) {
    out_ao = vec4(1.0, 0.0, 0.0, 0.0);
    return;
  }
  vec2 size = frame.size.xy;
  vec2 pc = vec2(pix) + 0.5;
  vec3 p = view_position(pc, g0.x);
  float radius = frame.ao2.w;
  float bias = frame.scene.w * frame.scene.y;
  float ang = rotation_angle(pix);
  float ca = cos(ang);
  float sa = sin(ang);
  int samples = int(frame.ao2.y);
  float occ = 0.0;
  float cnt = 0.0;
  for (int i = 0; i < samples; i++) {
    vec3 k = kernel.v[i].xyz;
    vec3 s = p + radius * vec3(ca * k.x - sa * k.y, sa * k.x + ca * k.y, k.z);
    vec4 clip = frame.proj * vec4(s, 1.0);
    if (clip.w <= 0.0) {
      continue;
    }
    vec2 sp = (clip.xy / clip.w * 0.5 + 0.5) * size;
    if (sp.x < 0.0 || sp.x >= size.x || sp.y < 0.0 || sp.y >= size.y) {
      continue;
    }
    cnt += 1.0;
    vec4 q = texelFetch(geo0, ivec2(sp), 0);
    float gap = abs(g0.x - q.x);
    if (q.y > 0.0 && q.x < -s.z - bias) {
      occ += (gap < radius) ? 1.0 : radius / gap;
    }
  }
  float ao = (cnt > 0.0) ? clamp(1.0 - frame.light.w * occ / cnt, 0.0, 1.0) : 1.0;
  out_ao = vec4(ao, 0.0, 0.0, 0.0); /* the AO alone (R32F) */
}
