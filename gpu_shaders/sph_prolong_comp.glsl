/* Add deposited levels onto the fine grid: dst = [dst +] [fine_scale fine] + sum_l scale<l>
 * trilinear(level<l>), each coarse grid sampled at fine cell centres (clamped at the
 * edges), exactly as core/sph_deposit.prolong does on the CPU. The deposited grids are
 * R32F images (FLOAT_LEVELS: the deposit added with float atomics) or R32UI images of
 * float bits (the compare-and-swap targets); dst is R32F.
 * Defines: LEVELS coarse images level0..level<LEVELS-1> (with shape<l>: xyz the shape, w
 * the ratio, and scales[l]: packed to keep the push constants within 128 bytes); FINE:
 * the fine level's image is bound too, times fine_scale; ADD: dst is added to, times
 * fine_scale (1, or the fine level's scale where dst is the fine level's own R32F image);
 * never both.
 *
 * One invocation per block of 2x2x2 fine voxels: for a ratio of 2 or more their coarse
 * samples lie in one 3x3x3 neighbourhood, loaded once (27 loads for 8 voxels, not 64),
 * and the trilinear interpolation runs axis by axis in the same order of operations as
 * one voxel at a time (so the result is the same to the bit). */
#if FLOAT_LEVELS
#  define COARSE(IMG, c) imageLoad(IMG, c).x
#else
#  define COARSE(IMG, c) uintBitsToFloat(imageLoad(IMG, c).x)
#endif

/* a, b or c by a lane-varying index 0, 1 or 2, as selects. */
float pick3(float a, float b, float c, int index)
{
  return index == 0 ? a : (index == 1 ? b : c);
}

#define PROLONG_BLOCK(NAME, IMG) \
  void NAME(ivec3 v0, int ratio, ivec3 shape, float scale, inout float value[8]) \
  { \
    vec3 xa = clamp((vec3(v0) + 0.5) / float(ratio) - 0.5, vec3(0.0), vec3(shape - 1)); \
    vec3 xb = clamp((vec3(v0 + 1) + 0.5) / float(ratio) - 0.5, vec3(0.0), vec3(shape - 1)); \
    ivec3 top = max(shape - 2, ivec3(0)); \
    ivec3 ia = min(ivec3(floor(xa)), top), ib = min(ivec3(floor(xb)), top); \
    ivec3 lo[2] = ivec3[2](ivec3(0), ib - ia); \
    ivec3 up[2] = ivec3[2](min(ia + 1, shape - 1) - ia, min(ib + 1, shape - 1) - ia); \
    vec3 f[2] = vec3[2](xa - vec3(ia), xb - vec3(ib)); \
    float c[27]; \
    for (int k = 0; k < 3; k++) { \
      for (int j = 0; j < 3; j++) { \
        for (int i = 0; i < 3; i++) { \
          c[(k * 3 + j) * 3 + i] = COARSE(IMG, min(ia + ivec3(i, j, k), shape - 1)); \
        } \
      } \
    } \
    float ax[18]; /* along x: row (k, j), fine dx */ \
    for (int r = 0; r < 9; r++) { \
      for (int d = 0; d < 2; d++) { \
        ax[r * 2 + d] = mix(pick3(c[r * 3], c[r * 3 + 1], c[r * 3 + 2], lo[d].x), \
                            pick3(c[r * 3], c[r * 3 + 1], c[r * 3 + 2], up[d].x), \
                            f[d].x); \
      } \
    } \
    float ay[12]; /* along y: k, fine dx, fine dy */ \
    for (int k = 0; k < 3; k++) { \
      for (int dx = 0; dx < 2; dx++) { \
        for (int dy = 0; dy < 2; dy++) { \
          float a = ax[(k * 3) * 2 + dx], b = ax[(k * 3 + 1) * 2 + dx], e = ax[(k * 3 + 2) * 2 + dx]; \
          ay[(k * 2 + dx) * 2 + dy] = mix(pick3(a, b, e, lo[dy].y), pick3(a, b, e, up[dy].y), f[dy].y); \
        } \
      } \
    } \
    for (int dz = 0; dz < 2; dz++) { \
      for (int dy = 0; dy < 2; dy++) { \
        for (int dx = 0; dx < 2; dx++) { \
          float a = ay[dx * 2 + dy], b = ay[(2 + dx) * 2 + dy], e = ay[(4 + dx) * 2 + dy]; \
          value[(dz * 2 + dy) * 2 + dx] += scale * mix(pick3(a, b, e, lo[dz].z), pick3(a, b, e, up[dz].z), f[dz].z); \
        } \
      } \
    } \
  }

PROLONG_BLOCK(add_level0, level0)
#if LEVELS > 1
PROLONG_BLOCK(add_level1, level1)
#endif
#if LEVELS > 2
PROLONG_BLOCK(add_level2, level2)
#endif
#if LEVELS > 3
PROLONG_BLOCK(add_level3, level3)
#endif

void main()
{
  ivec3 v0 = 2 * ivec3(gl_GlobalInvocationID);
  if (any(greaterThanEqual(v0, fine_shape))) {
    return;
  }
  float value[8];
  for (int n = 0; n < 8; n++) {
    ivec3 v = min(v0 + ivec3(n & 1, (n >> 1) & 1, n >> 2), fine_shape - 1);
    value[n] = 0.0;
#if ADD
    value[n] = fine_scale * imageLoad(dst, v).x;
#endif
#if FINE
    value[n] += fine_scale * COARSE(fine, v);
#endif
  }
  add_level0(v0, shape0.w, shape0.xyz, scales[0], value);
#if LEVELS > 1
  add_level1(v0, shape1.w, shape1.xyz, scales[1], value);
#endif
#if LEVELS > 2
  add_level2(v0, shape2.w, shape2.xyz, scales[2], value);
#endif
#if LEVELS > 3
  add_level3(v0, shape3.w, shape3.xyz, scales[3], value);
#endif
  for (int n = 0; n < 8; n++) {
    ivec3 v = v0 + ivec3(n & 1, (n >> 1) & 1, n >> 2);
    if (all(lessThan(v, fine_shape))) {
      imageStore(dst, v, vec4(value[n]));
    }
  }
}
