/* Ground-truth-based AO (Jimenez et al. 2016), the horizon-based method EEVEE's AO builds
 * on, as a peer of PointAO (twin: reference.gtao). Per pixel max(1, S/4) screen-space slices
 * turned by the pixel's tile cell; on each side the highest horizon within the AO distance,
 * faded out over its last GTAO_FADE; then the cosine-weighted visible arc between the two
 * horizons, integrated in closed form against the normal projected into the slice. */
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
  vec3 pos = view_position(pc, g0.x);
  vec3 nrm = oct_decode(g0.zw);
  float cell = float(pattern_cell(pix));
  float jitter = fract(0.5 + cell * GOLDEN);
  float radius = shell_radius(int(frame.ao2.x) - 1, depth_in_slab(g0.x));
  float ppu = pixels_per_unit(g0.x);
  float r_px = radius * ppu;
  vec3 view = is_ortho() ? vec3(0.0, 0.0, 1.0) : safe_normalize(-pos, vec3(0.0, 0.0, 1.0));
  int slices = max(1, int(frame.ao2.y) / 4);
  float total = 0.0;
  for (int s = 0; s < slices; s++) {
    float phi = 3.141592653589793 * (float(s) + (cell + 0.5) / float(PATTERN_CELLS)) / float(slices);
    vec2 dir = vec2(cos(phi), sin(phi));
    float horizon[2];
    for (int side = 0; side < 2; side++) {
      float sgn = (side == 0) ? 1.0 : -1.0;
      float best = -1.0;
      for (int k = 0; k < GTAO_STEPS; k++) {
        float dist = max((float(k) + jitter) / float(GTAO_STEPS) * r_px, 1.0);
        vec2 sp = pc + sgn * dir * dist;
        if (sp.x < 0.0 || sp.x >= size.x || sp.y < 0.0 || sp.y >= size.y) {
          break;
        }
        ivec2 qi = ivec2(sp);
        vec4 q = texelFetch(geo0, qi, 0);
        vec3 delta = view_position(vec2(qi) + 0.5, q.x) - pos;
        float len = length(delta);
        if (q.y <= 0.0 || len <= 1e-30) {
          continue;
        }
        float cos_h = dot(delta, view) / len;
        float fade = clamp((radius - len) / (GTAO_FADE * radius), 0.0, 1.0);
        best = max(best, -1.0 + (cos_h + 1.0) * fade);
      }
      horizon[side] = best;
    }
    vec3 d3 = vec3(dir, 0.0);
    vec3 ortho_dir = d3 - dot(d3, view) * view;
    vec3 axis = safe_normalize(cross(d3, view), vec3(0.0, 0.0, 1.0));
    vec3 proj_n = nrm - axis * dot(nrm, axis);
    float proj_len = length(proj_n);
    float sign_n = (dot(ortho_dir, proj_n) >= 0.0) ? 1.0 : -1.0;
    float cos_n = clamp(dot(proj_n, view) / max(proj_len, 1e-30), -1.0, 1.0);
    float n_ang = sign_n * acos(cos_n);
    float h1 = n_ang + min(acos(clamp(horizon[0], -1.0, 1.0)) - n_ang, 1.5707963267948966);
    float h0 = n_ang + max(-acos(clamp(horizon[1], -1.0, 1.0)) - n_ang, -1.5707963267948966);
    float sin_n = sin(n_ang);
    float arc = (-cos(2.0 * h0 - n_ang) + cos_n + 2.0 * h0 * sin_n) + (-cos(2.0 * h1 - n_ang) + cos_n + 2.0 * h1 * sin_n);
    total += proj_len * 0.25 * arc;
  }
  float vis = clamp(total / float(slices), 0.0, 1.0);
  out_ao = vec4(pow(vis, frame.ao.z), 0.0, 0.0, 0.0); /* the AO alone (R32F) */
}
