/* Uniform block shared by every stage; filled by pointao_addon/chain.py (pack_frame).
 * Only vec4 and mat4 members, so std140 needs no padding rules. */
struct FrameData {
  mat4 view;          /* local-origin world -> view space */
  mat4 proj;          /* view -> clip */
  vec4 size;          /* W, H, 1/W, 1/H */
  vec4 clip;          /* near, far, is_ortho, ppu_coeff = (H/2) * P[1][1] */
  vec4 scene;         /* z_lo, D, 1/D, depth bias (in units of D) */
  vec4 ao;            /* r0, reach unit u (scene units), strength, thickness scale */
  vec4 ao2;           /* levels, samples, depth scaling c, SSAO radius (scene units) */
  vec4 light;         /* light direction (view space, unit), SSAO strength */
  vec4 background;    /* premultiplied RGBA of the background */
  vec4 shade;         /* show AO only, unused, blur tolerance (scene units), unused */
  vec4 level_size[8]; /* pyramid level sizes (w, h, 0, 0) */
};

struct KernelData {
  vec4 v[512]; /* [level * 64 + sample]: xyz sample vector, w its length */
};
