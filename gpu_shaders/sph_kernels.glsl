/* SPH kernels with support 2h: sph_kernel(q) = C f(q), W = sph_kernel(r / h) / h^3.
 * The formulas and constants are those of addon/sph_kernels.py (one per KERNEL_* define). */
float sph_kernel(float q)
{
  if (q >= 2.0) {
    return 0.0;
  }
#if defined(KERNEL_CUBIC)
  float t = 2.0 - q;
  return KERNEL_NORM * (q < 1.0 ? 1.0 - 1.5 * q * q + 0.75 * q * q * q : 0.25 * t * t * t);
#elif defined(KERNEL_QUINTIC)
  float s = 1.5 * q;
  float a = 3.0 - s, b = max(2.0 - s, 0.0), c = max(1.0 - s, 0.0);
  float a2 = a * a, b2 = b * b, c2 = c * c;
  return KERNEL_NORM * (a2 * a2 * a - 6.0 * b2 * b2 * b + 15.0 * c2 * c2 * c);
#else
  float t = 1.0 - 0.5 * q;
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
