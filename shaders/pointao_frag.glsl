/* PointAO (paper section 4; formulas and guards documented in pointao_addon/reference.py,
 * function pointao, which is this stage's NumPy twin). fetch_level() is generated for the
 * number of levels in use, so only the levels the method reads are bound. */
void main()
{
  ivec2 pix = ivec2(gl_FragCoord.xy);
  vec4 g0 = fetch_level(0, pix);
  if (g0.y <= 0.0) {
    out_ao = vec4(1.0);
    return;
  }
  vec2 size = frame.size.xy;
  vec2 pc = vec2(pix) + 0.5;
  float z0 = g0.x;
  vec3 n0 = oct_decode(g0.zw);
  float z_lo = frame.scene.x;
  float inv_d = frame.scene.z;
  float bias = frame.scene.w;
  float r0 = frame.ao.x;
  float falloff = frame.ao.w;
  float depth_factor = frame.ao2.z;
  int samples = int(frame.ao2.y);

  /* z(P): pixels per scene unit at this depth times the reach unit; clamped (camera very
   * close to a point). */
  float ppu = is_ortho() ? frame.clip.w : frame.clip.w / max(z0, 1e-20);
  float zoom = min(ppu * frame.ao.y, 4.0 * size.y);
  float inv_ppu = 1.0 / max(ppu, 1e-30);

  float ang = rotation_angle(pix);
  float ca = cos(ang);
  float sa = sin(ang);
  float total = 0.0;
  float used = 0.0;
  for (int l = 0; l < LEVELS; l++) {
    vec2 lsz = frame.level_size[l].xy;
    vec2 scale = lsz / size;
    ivec2 lmax = ivec2(lsz) - 1;
    vec4 own = fetch_level(l, min(ivec2(pc * scale), lmax));
    bool own_ok = own.y > 0.0;
    float zl = own_ok ? own.x : z0;
    vec3 nl = own_ok ? oct_decode(own.zw) : n0;
    float dl = clamp((zl - z_lo) * inv_d, 0.0, 1.0);
    float j = float(l + 1);
    float radius = zoom * (j * j + j * r0) / (1.0 - depth_factor * dl);
    /* depth falloff: `falloff` level radii (reference.depth_lambda) */
    float lam = max(falloff * radius * inv_ppu * inv_d, 2.0 * bias);
    float acc = 0.0;
    float cnt = 0.0;
    for (int i = 0; i < samples; i++) {
      vec4 k = kernel.v[l * 64 + i];
      vec3 w = vec3(ca * k.x - sa * k.y, sa * k.x + ca * k.y, k.z);
      if (dot(w, nl) < 0.0) {
        w = -w;
      }
      vec2 sp = pc + radius * w.xy;
      if (sp.x < 0.0 || sp.x >= size.x || sp.y < 0.0 || sp.y >= size.y) {
        continue; /* off-screen: not counted in N_l */
      }
      cnt += 1.0;
      vec4 q = fetch_level(l, clamp(ivec2(sp * scale), ivec2(0), lmax));
      float dz = (zl - q.x) * inv_d;
      float z_s = zl - w.z * radius * inv_ppu; /* depth of the sample point P + R w */
      if (q.y > 0.0 && dz > bias && (z_s - q.x) * inv_d > bias) {
        float gd = 1.0 - smoothstep(bias, lam, dz);
        acc += gd * (dot(w, nl) / k.w) * q.y;
      }
    }
    if (cnt > 0.0) {
      total += acc / cnt;
      used += 1.0;
    }
  }
  /* 2 = 1 / E<w, n> of the kernel (reference.COSINE_NORM) */
  float ao = (used > 0.0) ? clamp(1.0 - 2.0 * frame.ao.z * total / used, 0.0, 1.0) : 1.0;
  out_ao = vec4(ao, 0.0, 0.0, 1.0);
}
