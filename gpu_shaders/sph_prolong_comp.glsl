/* Add deposited levels onto the fine grid: dst = [dst +] [scale0 fine] + sum_l scale_l
 * trilinear(level_l), each coarse grid sampled at fine cell centres (clamped at the
 * edges), exactly as addon/sph_deposit.prolong does on the CPU. The deposited grids hold
 * float bits in R32UI images (the deposit's compare-and-swap targets); dst is R32F.
 * Defines: LEVELS coarse images level0..level<LEVELS-1> (with ratio<l>, shape<l>,
 * scale<l>); FINE: the fine level's image is bound too; ADD: dst is added to. */
/* trilinear<l>(v): coarse level l at fine cell v (one function per bound image). */
#define COARSE(IMG, c) uintBitsToFloat(imageLoad(IMG, c).x)
#define TRILINEAR(NAME, IMG) \
  float NAME(ivec3 v, int ratio, ivec3 shape) \
  { \
    vec3 x = clamp((vec3(v) + 0.5) / float(ratio) - 0.5, vec3(0.0), vec3(shape - 1)); \
    ivec3 i0 = min(ivec3(floor(x)), max(shape - 2, ivec3(0))); \
    ivec3 i1 = min(i0 + 1, shape - 1); \
    vec3 f = x - vec3(i0); \
    float c00 = mix(COARSE(IMG, ivec3(i0.x, i0.y, i0.z)), COARSE(IMG, ivec3(i1.x, i0.y, i0.z)), f.x); \
    float c10 = mix(COARSE(IMG, ivec3(i0.x, i1.y, i0.z)), COARSE(IMG, ivec3(i1.x, i1.y, i0.z)), f.x); \
    float c01 = mix(COARSE(IMG, ivec3(i0.x, i0.y, i1.z)), COARSE(IMG, ivec3(i1.x, i0.y, i1.z)), f.x); \
    float c11 = mix(COARSE(IMG, ivec3(i0.x, i1.y, i1.z)), COARSE(IMG, ivec3(i1.x, i1.y, i1.z)), f.x); \
    return mix(mix(c00, c10, f.y), mix(c01, c11, f.y), f.z); \
  }

TRILINEAR(trilinear0, level0)
#if LEVELS > 1
TRILINEAR(trilinear1, level1)
#endif
#if LEVELS > 2
TRILINEAR(trilinear2, level2)
#endif
#if LEVELS > 3
TRILINEAR(trilinear3, level3)
#endif

void main()
{
  ivec3 v = ivec3(gl_GlobalInvocationID);
  if (any(greaterThanEqual(v, fine_shape))) {
    return;
  }
  float value = 0.0;
#if ADD
  value = imageLoad(dst, v).x;
#endif
#if FINE
  value += fine_scale * uintBitsToFloat(imageLoad(fine, v).x);
#endif
  value += scale0 * trilinear0(v, ratio0, shape0);
#if LEVELS > 1
  value += scale1 * trilinear1(v, ratio1, shape1);
#endif
#if LEVELS > 2
  value += scale2 * trilinear2(v, ratio2, shape2);
#endif
#if LEVELS > 3
  value += scale3 * trilinear3(v, ratio3, shape3);
#endif
  imageStore(dst, v, vec4(value));
}
