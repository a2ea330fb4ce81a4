/* Depth the AO stages write on background pixels: fails every blur depth test. */
#define BACKGROUND_Z 3.0e38

/* Shared helpers: octahedral normal encoding and guarded normalisation.
 * Twins: oct_encode / oct_decode / safe_normalize in pointao_addon/reference.py. */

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

/* Per-pixel kernel rotation: 4x4 interleaved pattern (twin: rotation_angle). */
float rotation_angle(ivec2 pix)
{
  const int order[16] = int[16](0, 8, 2, 10, 12, 4, 14, 6, 3, 11, 1, 9, 15, 7, 13, 5);
  int k = order[(pix.y & 3) * 4 + (pix.x & 3)];
  return (float(k) + 0.5) * (6.283185307179586 / 16.0);
}
