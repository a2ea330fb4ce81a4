/* Constants shared with the NumPy twin (pointao_addon/core/reference.py) arrive as defines
 * from gpu/shader_lib.py (BACKGROUND_Z, NEAR_STEPS, PATTERN, ...), and the FrameData and
 * KernelData blocks are generated: one source, pointao_addon/core/contract.py. */

/* Shared helpers: octahedral normal encoding and guarded normalisation.
 * Twins: oct_encode / oct_decode / safe_normalize in pointao_addon/core/reference.py. */

vec3 safe_normalize(vec3 v, vec3 fallback)
{
  float len = length(v);
  return (len > 1e-12) ? v / len : fallback;
}

vec2 oct_encode(vec3 n)
{
  float s = abs(n.x) + abs(n.y) + abs(n.z);
  vec2 p = n.xy / ((s > 0.0) ? s : 1.0);
  if (n.z < 0.0) {
    vec2 sgn = vec2((p.x >= 0.0) ? 1.0 : -1.0, (p.y >= 0.0) ? 1.0 : -1.0);
    p = (1.0 - abs(p.yx)) * sgn;
  }
  return p;
}

vec3 oct_decode(vec2 e)
{
  float z = 1.0 - abs(e.x) - abs(e.y);
  float t = max(-z, 0.0);
  vec3 v = vec3(e.x + ((e.x >= 0.0) ? -t : t), e.y + ((e.y >= 0.0) ? -t : t), z);
  return safe_normalize(v, vec3(0.0, 0.0, 1.0));
}

bool is_ortho()
{
  return frame.clip.z > 0.5;
}

/* Pixels per scene unit at view depth z (twin: reference.pixels_per_unit). */
float pixels_per_unit(float z)
{
  return is_ortho() ? frame.clip.w : frame.clip.w / max(z, 1e-20);
}

/* Cell 0..15 of a pixel in the 4x4 interleaved tile (twin: pattern_cell). */
int pattern_cell(ivec2 pix)
{
  const int order[PATTERN_CELLS] = PATTERN;
  return order[(pix.y % PATTERN_SIDE) * PATTERN_SIDE + (pix.x % PATTERN_SIDE)];
}

/* Per-pixel kernel rotation of SSAO (twin: rotation_angle). */
float rotation_angle(ivec2 pix)
{
  return (float(pattern_cell(pix)) + 0.5) * (6.283185307179586 / float(PATTERN_CELLS));
}

/* View-space position of the surface at pixel centre pc (level-0 pixels), view depth z
 * (twin: view_position). */
vec3 view_position(vec2 pc, float z)
{
  vec2 ndc = pc * frame.size.zw * 2.0 - 1.0;
  mat4 pm = frame.proj;
  if (is_ortho()) {
    return vec3((ndc.x - pm[3][0]) / pm[0][0], (ndc.y - pm[3][1]) / pm[1][1], -z);
  }
  return vec3(z * (ndc.x + pm[2][0]) / pm[0][0], z * (ndc.y + pm[2][1]) / pm[1][1], -z);
}

/* Level-0 pixel coordinates of a view-space point; false when it is off the image or not in
 * front of the near plane (twin: project). */
bool project_point(vec3 s, out vec2 sp)
{
  vec4 clip = frame.proj * vec4(s, 1.0);
  sp = vec2(0.0);
  if (clip.w <= 0.0 || -s.z <= frame.clip.x) {
    return false;
  }
  sp = (clip.xy / clip.w * 0.5 + 0.5) * frame.size.xy;
  return sp.x >= 0.0 && sp.x < frame.size.x && sp.y >= 0.0 && sp.y < frame.size.y;
}

/* Orthonormal frame around a unit normal without a division by zero (Duff et al. 2017;
 * twin: tangent_frame). */
void tangent_frame(vec3 n, out vec3 t, out vec3 b)
{
  float s = (n.z >= 0.0) ? 1.0 : -1.0;
  float a = -1.0 / (s + n.z);
  float c = n.x * n.y * a;
  t = vec3(1.0 + s * n.x * n.x * a, s * c, -s * n.x);
  b = vec3(c, s + n.y * n.y * a, -n.y);
}

/* Ray i of a pixel in tile cell `cell`: member i * 16 + cell of a cosine-distributed
 * Fibonacci set of 16 S directions (z = the normal), and its step jitter (twin:
 * ray_direction). */
vec3 ray_local(int i, float cell, int samples, out float jitter)
{
  float m = float(i * PATTERN_CELLS) + cell;
  float u = (m + 0.5) / float(PATTERN_CELLS * samples);
  float cos_t = sqrt(max(1.0 - u, 0.0));
  float sin_t = sqrt(u);
  float phi = 6.283185307179586 * fract(m * GOLDEN);
  jitter = fract(0.5 + m * JITTER);
  return vec3(sin_t * cos(phi), sin_t * sin(phi), cos_t);
}

/* Outer radius R_l of distance shell l in scene units, d = P's depth over the scene's depth
 * slab (twin: shell_radius). j counts from 1: j = 0 would give radius 0. */
float shell_radius(int l, float d)
{
  float j = float(l + 1);
  return frame.ao.y * (j * j + j * frame.ao.x) / (1.0 - frame.ao2.z * d);
}

float depth_in_slab(float z)
{
  return clamp((z - frame.scene.x) * frame.scene.z, 0.0, 1.0);
}

/* Window-space (pixel) bounding box [lo, hi] of the sphere with view-space centre c and
 * radius r: in a perspective view the tangent planes through the eye containing the y axis
 * (x extent) and the x axis (y extent), x / depth = (a b +- r sqrt(a^2 + b^2 - r^2)) /
 * (b^2 - r^2) with a = c.x, b = -c.z; in an orthographic view c +- r. False when there is no
 * finite box: the sphere reaches the plane of the eye (twin: chain.sprite_bound bounds it). */
bool sphere_pixel_box(vec3 c, float r, out vec2 lo, out vec2 hi)
{
  mat4 pm = frame.proj;
  vec2 scale = vec2(pm[0][0], pm[1][1]);
  vec2 ndc_lo, ndc_hi;
  lo = vec2(0.0);
  hi = vec2(0.0);
  if (is_ortho()) {
    vec2 ndc = scale * c.xy + vec2(pm[2][0], pm[2][1]) * c.z + vec2(pm[3][0], pm[3][1]);
    ndc_lo = ndc - abs(scale) * r;
    ndc_hi = ndc + abs(scale) * r;
  }
  else {
    float b = -c.z;
    float den = b * b - r * r;
    if (!(b > 0.0 && den > 0.0)) {
      return false;
    }
    vec2 root = r * sqrt(c.xy * c.xy + den);
    ndc_lo = scale * ((c.xy * b - root) / den) - vec2(pm[2][0], pm[2][1]);
    ndc_hi = scale * ((c.xy * b + root) / den) - vec2(pm[2][0], pm[2][1]);
  }
  vec2 p0 = (ndc_lo * 0.5 + 0.5) * frame.size.xy;
  vec2 p1 = (ndc_hi * 0.5 + 0.5) * frame.size.xy;
  lo = min(p0, p1);
  hi = max(p0, p1);
  return true;
}

/* Side in pixels of the point sprite centred at `mid` that covers [lo, hi], with a quarter
 * pixel of margin for rounding (the square covers the pixel centres inside it). */
float sprite_side(vec2 lo, vec2 hi, vec2 mid)
{
  vec2 ext = max(hi - mid, mid - lo);
  return 2.0 * max(ext.x, ext.y) + SPRITE_MARGIN;
}
