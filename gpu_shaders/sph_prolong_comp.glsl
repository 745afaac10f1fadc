/* Add one deposited level to the fine grid: dst += scale * trilinear(src), the coarse
 * grid sampled at fine cell centres (clamped at the edges), exactly as
 * addon/sph_deposit.prolong does on the CPU (ratio 1 copies). src holds float bits in an
 * R32UI image (the deposit's compare-and-swap target); dst is the R32F result. */
float coarse_value(ivec3 c)
{
  return uintBitsToFloat(imageLoad(src, c).x);
}

void main()
{
  ivec3 v = ivec3(gl_GlobalInvocationID);
  if (any(greaterThanEqual(v, fine_shape))) {
    return;
  }
  vec3 x = clamp((vec3(v) + 0.5) / float(ratio) - 0.5, vec3(0.0), vec3(coarse_shape - 1));
  ivec3 i0 = min(ivec3(floor(x)), max(coarse_shape - 2, ivec3(0)));
  ivec3 i1 = min(i0 + 1, coarse_shape - 1);
  vec3 f = x - vec3(i0);
  float c00 = mix(coarse_value(ivec3(i0.x, i0.y, i0.z)), coarse_value(ivec3(i1.x, i0.y, i0.z)), f.x);
  float c10 = mix(coarse_value(ivec3(i0.x, i1.y, i0.z)), coarse_value(ivec3(i1.x, i1.y, i0.z)), f.x);
  float c01 = mix(coarse_value(ivec3(i0.x, i0.y, i1.z)), coarse_value(ivec3(i1.x, i0.y, i1.z)), f.x);
  float c11 = mix(coarse_value(ivec3(i0.x, i1.y, i1.z)), coarse_value(ivec3(i1.x, i1.y, i1.z)), f.x);
  float value = mix(mix(c00, c10, f.y), mix(c01, c11, f.y), f.z);
  imageStore(dst, v, vec4(imageLoad(dst, v).x + scale * value));
}
