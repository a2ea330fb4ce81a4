/* PointAO (paper section 4; formulas and guards documented in pointao_addon/reference.py,
 * function pointao, which is this stage's NumPy twin). The level loop is unrolled by the
 * generated ACCUMULATE_LEVELS macro, one call per pyramid level in use, each with its own
 * sampler: only the levels the method reads are bound. */

struct PixelInfo {
  vec2 pc;      /* pixel centre, level-0 pixels */
  float z0;     /* view depth at level 0 */
  vec3 n0;      /* view normal at level 0 */
  float zoom;   /* z(P), pixels per reach unit */
  float inv_ppu;
  float ca, sa; /* kernel rotation */
};

void accumulate_level(sampler2D lvl, int l, PixelInfo px, inout float total, inout float used)
{
  vec2 size = frame.size.xy;
  float inv_d = frame.scene.z;
  float bias = frame.scene.w;
  vec2 lsz = frame.level_size[l].xy;
  vec2 scale = lsz / size;
  ivec2 lmax = ivec2(lsz) - 1;
  vec4 own = texelFetch(lvl, min(ivec2(px.pc * scale), lmax), 0);
  bool own_ok = own.y > 0.0;
  float zl = own_ok ? own.x : px.z0;
  vec3 nl = own_ok ? oct_decode(own.zw) : px.n0;
  /* Guard, changes the paper's formula: d is P's depth over the scene's depth slab, not over
   * the clip range, and 1/(1 - d) becomes 1/(1 - c d) with c = 0.75, so the factor stays in
   * [1, 4] (the paper's is infinite at the far plane). j counts from 1 (j = 0 gives radius 0). */
  float dl = clamp((zl - frame.scene.x) * inv_d, 0.0, 1.0);
  float j = float(l + 1);
  float radius = px.zoom * (j * j + j * frame.ao.x) / (1.0 - frame.ao2.z * dl);
  /* Depth falloff: `falloff` level radii (reference.depth_lambda). Changes LineAO's
   * falloff * (1 - l/(L-1))^2, which is 0/0 for L = 1 and reverses smoothstep's edges on the
   * last level; the floor 2*bias keeps the edges ordered. */
  float lam = max(frame.ao.w * radius * px.inv_ppu * inv_d, 2.0 * bias);
  float rise = radius * px.inv_ppu; /* scene units per unit of w.z */
  int samples = int(frame.ao2.y);
  float acc = 0.0;
  float cnt = 0.0;
  for (int i = 0; i < samples; i++) {
    vec4 k = kernel.v[l * 64 + i];
    vec3 w = vec3(px.ca * k.x - px.sa * k.y, px.sa * k.x + px.ca * k.y, k.z);
    float wn = dot(w, nl);
    if (wn < 0.0) {
      w = -w;
      wn = -wn;
    }
    vec2 sp = px.pc + radius * w.xy;
    if (sp.x < 0.0 || sp.x >= size.x || sp.y < 0.0 || sp.y >= size.y) {
      continue; /* off-screen: not counted in N_l */
    }
    cnt += 1.0;
    vec2 q = texelFetch(lvl, clamp(ivec2(sp * scale), ivec2(0), lmax), 0).xy;
    float dz = (zl - q.x) * inv_d;
    float z_s = zl - w.z * rise; /* depth of the sample point P + R w */
    if (q.y > 0.0 && dz > bias && (z_s - q.x) * inv_d > bias) {
      acc += (1.0 - smoothstep(bias, lam, dz)) * (wn / k.w) * q.y;
    }
  }
  if (cnt > 0.0) {
    total += acc / cnt;
    used += 1.0;
  }
}

void setup_pixel(inout PixelInfo px, vec4 g, ivec2 pattern)
{
  px.z0 = g.x;
  px.n0 = oct_decode(g.zw);
  /* z(P): pixels per scene unit at this depth times the reach unit; clamped (camera very
   * close to a point). */
  float ppu = is_ortho() ? frame.clip.w : frame.clip.w / max(px.z0, 1e-20);
  px.zoom = min(ppu * frame.ao.y, 4.0 * frame.size.y);
  px.inv_ppu = 1.0 / max(ppu, 1e-30);
  float ang = rotation_angle(pattern);
  px.ca = cos(ang);
  px.sa = sin(ang);
}

#ifdef OUTER_LEVELS
/* Levels 1..L-1 on the level-1 grid (half resolution): summed occlusion, levels used, depth.
 * Twin: reference.outer_levels. */
void main()
{
  ivec2 t = ivec2(gl_FragCoord.xy);
  vec4 g1 = texelFetch(lvl1, t, 0);
  if (g1.y <= 0.0) {
    out_ao = vec4(0.0, 0.0, BACKGROUND_Z, 1.0);
    return;
  }
  PixelInfo px;
  px.pc = (vec2(t) + 0.5) * (frame.size.xy / frame.level_size[1].xy);
  setup_pixel(px, g1, t);
  float total = 0.0;
  float used = 0.0;
  ACCUMULATE_LEVELS
  out_ao = vec4(total, used, g1.x, 1.0);
}
#else

#  ifdef SPLIT
/* Joint-bilateral upsampling of the outer levels' sums (twin: reference.upsample_outer). */
void add_outer_levels(vec2 pc, float z0, float inv_ppu, inout float total, inout float used)
{
  vec2 lsz = frame.level_size[1].xy;
  vec2 cpos = pc * (lsz / frame.size.xy) - 0.5;
  vec2 b = floor(cpos);
  vec2 f = cpos - b;
  ivec2 lmax = ivec2(lsz) - 1;
  float lim = frame.shade.z + 16.0 * inv_ppu;
  float wsum = 0.0, tsum = 0.0, usum = 0.0;
  float best = 3.4e38, best_t = 0.0, best_u = 0.0;
  for (int dy = 0; dy < 2; dy++) {
    for (int dx = 0; dx < 2; dx++) {
      vec3 c = texelFetch(outer_tex, clamp(ivec2(b) + ivec2(dx, dy), ivec2(0), lmax), 0).xyz;
      float wb = ((dx == 1) ? f.x : 1.0 - f.x) * ((dy == 1) ? f.y : 1.0 - f.y);
      float gap = abs(c.z - z0);
      bool fg = c.z < BACKGROUND_Z;
      if (fg && gap <= lim) {
        float wt = wb + 1e-4;
        wsum += wt;
        tsum += wt * c.x;
        usum += wt * c.y;
      }
      if (fg && gap < best) {
        best = gap;
        best_t = c.x;
        best_u = c.y;
      }
    }
  }
  total += (wsum > 0.0) ? tsum / wsum : best_t;
  used += (wsum > 0.0) ? usum / wsum : best_u;
}
#  endif

void main()
{
  ivec2 pix = ivec2(gl_FragCoord.xy);
  vec4 g0 = texelFetch(lvl0, pix, 0);
  if (g0.y <= 0.0) {
    out_ao = vec4(1.0, BACKGROUND_Z, 0.0, 1.0);
    return;
  }
  PixelInfo px;
  px.pc = vec2(pix) + 0.5;
  setup_pixel(px, g0, pix);
  float total = 0.0;
  float used = 0.0;
  ACCUMULATE_LEVELS
#  ifdef SPLIT
  add_outer_levels(px.pc, px.z0, px.inv_ppu, total, used);
#  endif
  /* 2 = 1 / E<w, n> of the kernel (reference.COSINE_NORM) */
  float ao = (used > 0.0) ? clamp(1.0 - 2.0 * frame.ao.z * total / used, 0.0, 1.0) : 1.0;
  out_ao = vec4(ao, px.z0, 0.0, 1.0);
}
#endif
