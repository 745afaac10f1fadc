/* SPH kernels with support 2h: sph_kernel(q) = C f(q), W = sph_kernel(r / h) / h^3.
 * The formulas and constants are those of core/sph_kernels.py (one per KERNEL_* define),
 * written without branches (each piece clamped at 0): on llvmpipe a branch inside the
 * deposit loops costs more than the arithmetic. */
float sph_kernel(float q)
{
#if defined(KERNEL_CUBIC)
  /* 1/4 (2 - q)^3 - (1 - q)^3 is 1 - 3/2 q^2 + 3/4 q^3 for q < 1. */
  float t = max(2.0 - q, 0.0), a = max(1.0 - q, 0.0);
  return KERNEL_NORM * (0.25 * t * t * t - a * a * a);
#elif defined(KERNEL_QUINTIC)
  float s = 1.5 * q;
  float a = max(3.0 - s, 0.0), b = max(2.0 - s, 0.0), c = max(1.0 - s, 0.0);
  float a2 = a * a, b2 = b * b, c2 = c * c;
  return KERNEL_NORM * (a2 * a2 * a - 6.0 * b2 * b2 * b + 15.0 * c2 * c2 * c);
#else
  float t = max(1.0 - 0.5 * q, 0.0);
  float t2 = t * t, t4 = t2 * t2;
#  if defined(KERNEL_WENDLAND_C2)
  return KERNEL_NORM * t4 * (1.0 + 2.0 * q);
#  elif defined(KERNEL_WENDLAND_C4)
  return KERNEL_NORM * t4 * t2 * (1.0 + 3.0 * q + (35.0 / 12.0) * q * q);
#  else /* KERNEL_WENDLAND_C6 */
  return KERNEL_NORM * t4 * t4 * (1.0 + 4.0 * q + 6.25 * q * q + 4.0 * q * q * q);
#  endif
#endif
}

/* float kernel_tail(float u), the kernel's 1D marginal tail T(u) for 0 <= u <= 2
 * (core/sph_kernels.py, Kernel.tail), follows this file: deposit_shader writes it. */
