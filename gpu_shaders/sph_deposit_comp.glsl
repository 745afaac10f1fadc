/* Deposit SPH particles into up to 4 quantity grids (see core/sph_deposit.py).
 *
 * One invocation per particle, in voxel units: lengths in the smallest voxel side, spacing
 * the voxel relative to it, quantities scaled to at most 1 (the caller rescales).
 * particle_tex: centre (level voxel indices), h;
 * sample_tex: sub-points per axis (0: the separable cell integral), explicit-normalisation flag; quantity_tex: what the
 * particle carries into grid0..3. With FLOAT_ATOMICS the grids are R32F images added to
 * with imageAtomicAdd (GL_NV_shader_atomic_float); otherwise R32UI images holding float
 * bits, added to with a compare-and-swap loop (portable). */

#if FLOAT_ATOMICS
#  define ATOMIC_ADD_FLOAT(image, v, add) imageAtomicAdd(image, v, add);
#else
/* value += add on one texel, as a compare-and-swap loop on the float's bits. */
#  define ATOMIC_ADD_FLOAT(image, v, add) \
    { \
      uint old_bits = imageLoad(image, v).x; \
      for (int attempt = 0; attempt < 1000000; attempt++) { \
        uint seen = imageAtomicCompSwap(image, v, old_bits, floatBitsToUint(uintBitsToFloat(old_bits) + (add))); \
        if (seen == old_bits) { \
          break; \
        } \
        old_bits = seen; \
      } \
    }
#endif

void deposit(ivec3 v, float w, vec4 q)
{
  ATOMIC_ADD_FLOAT(grid0, v, w * q.x);
#if NQ > 1
  ATOMIC_ADD_FLOAT(grid1, v, w * q.y);
#endif
#if NQ > 2
  ATOMIC_ADD_FLOAT(grid2, v, w * q.z);
#endif
#if NQ > 3
  ATOMIC_ADD_FLOAT(grid3, v, w * q.w);
#endif
}

void deposit_point_mass(ivec3 v, vec4 q)
{
  if (all(greaterThanEqual(v, ivec3(0))) && all(lessThan(v, grid_shape))) {
    deposit(v, 1.0 / voxel_volume, q);
  }
}

/* A particle below a voxel (s = 0): the separable cell integral, each voxel's share the
 * product of the kernel's 1D marginal integrated over the voxel's extent along each axis
 * (core/sph_deposit.py). The factors sum to 1 along each axis: no normalisation pass. */
/* The fraction of the kernel's mass below x = u h along one axis (Kernel.cdf). */
float kernel_cdf(float u)
{
  float t = kernel_tail(min(abs(u), 2.0));
  return u >= 0.0 ? 1.0 - t : t;
}

void deposit_box(vec3 c, float h, vec4 q)
{
  vec3 to_u = spacing / h;
  vec3 reach = 2.0 * h / spacing;
  ivec3 lo = max(ivec3(ceil(c - reach - 0.5)), ivec3(0));
  ivec3 hi = min(ivec3(floor(c + reach + 0.5)), grid_shape - 1);
  /* Each axis's factors: differences of the marginal's CDF at the voxels' faces. */
  float fx[BOX_ROW], fy[BOX_ROW];
  float below = kernel_cdf((float(lo.x) - 0.5 - c.x) * to_u.x);
  for (int i = lo.x; i <= hi.x; i++) {
    float next = kernel_cdf((float(i) + 0.5 - c.x) * to_u.x);
    fx[i - lo.x] = max(next - below, 0.0);
    below = next;
  }
  below = kernel_cdf((float(lo.y) - 0.5 - c.y) * to_u.y);
  for (int j = lo.y; j <= hi.y; j++) {
    float next = kernel_cdf((float(j) + 0.5 - c.y) * to_u.y);
    fy[j - lo.y] = max(next - below, 0.0) / voxel_volume;
    below = next;
  }
  below = kernel_cdf((float(lo.z) - 0.5 - c.z) * to_u.z);
  for (int k = lo.z; k <= hi.z; k++) {
    float next = kernel_cdf((float(k) + 0.5 - c.z) * to_u.z);
    float fz = max(next - below, 0.0);
    below = next;
    if (fz <= 0.0) {
      continue;
    }
    for (int j = lo.y; j <= hi.y; j++) {
      float fyz = fz * fy[j - lo.y];
      if (fyz <= 0.0) {
        continue;
      }
      for (int i = lo.x; i <= hi.x; i++) {
        float w = fx[i - lo.x] * fyz;
        if (w > 0.0) {
          deposit(ivec3(i, j, k), w, q);
        }
      }
    }
  }
}

/* Mean of W over the s^3 sub-points of voxel v (s = 1: W at the centre). */
float voxel_weight(vec3 v, vec3 c, float inv_h, int s)
{
  if (s == 1) {
    return sph_kernel(length((v - c) * spacing) * inv_h);
  }
  float sum = 0.0, fs = float(s);
  for (int a = 0; a < s; a++) {
    for (int b = 0; b < s; b++) {
      for (int d = 0; d < s; d++) {
        vec3 sub = (vec3(a, b, d) + 0.5) / fs - 0.5;
        sum += sph_kernel(length((v + sub - c) * spacing) * inv_h);
      }
    }
  }
  return sum / (fs * fs * fs);
}

/* The sum of W over the voxel centres (point samples, s = 1) in the support sphere
 * (radius 2h) of a particle at c, over its whole footprint [lo, hi] (unclipped by the
 * grid), row by row; the voxels outside the sphere have W = 0. */
float point_total(vec3 c, float h, float inv_h, ivec3 lo, ivec3 hi)
{
  float radius2 = 4.0 * h * h;
  float total = 0.0;
  for (int k = lo.z; k <= hi.z; k++) {
    float dz = (float(k) - c.z) * spacing.z;
    for (int j = lo.y; j <= hi.y; j++) {
      float dy = (float(j) - c.y) * spacing.y;
      float rest = radius2 - dz * dz - dy * dy;
      if (rest <= 0.0) {
        continue;
      }
      float half_width = sqrt(rest) / spacing.x;
      int i0 = int(ceil(c.x - half_width)), i1 = int(floor(c.x + half_width));
      for (int i = i0; i <= i1; i++) {
        total += sph_kernel(length(vec3((float(i) - c.x) * spacing.x, dy, dz)) * inv_h);
      }
    }
  }
  return total;
}

/* Point samples (most particles): q times W at each voxel centre times factor deposited
 * into the grid's voxels of [lo, hi] (clipped to the grid) whose centres lie in the
 * support sphere, row by row. */
void deposit_points(vec3 c, float h, float inv_h, ivec3 lo, ivec3 hi, float factor, vec4 q)
{
  float radius2 = 4.0 * h * h;
  for (int k = lo.z; k <= hi.z; k++) {
    float dz = (float(k) - c.z) * spacing.z;
    for (int j = lo.y; j <= hi.y; j++) {
      float dy = (float(j) - c.y) * spacing.y;
      float rest = radius2 - dz * dz - dy * dy;
      if (rest <= 0.0) {
        continue;
      }
      float half_width = sqrt(rest) / spacing.x;
      int i0 = max(int(ceil(c.x - half_width)), 0), i1 = min(int(floor(c.x + half_width)), grid_shape.x - 1);
      for (int i = i0; i <= i1; i++) {
        float w = sph_kernel(length(vec3((float(i) - c.x) * spacing.x, dy, dz)) * inv_h);
        if (w > 0.0) {
          deposit(ivec3(i, j, k), w * factor, q);
        }
      }
    }
  }
}

/* s > 1: the sum over the whole (unclipped) footprint's voxels of the mean of W over each
 * one's s^3 sub-points. It runs over the sub-point lattice (spacing 1 / s, sub-point a of
 * voxel v at v + (a + 1/2) / s - 1/2) row by row inside the support sphere only: the
 * sub-points outside it have W = 0. */
float subsample_total(vec3 c, float h, float inv_h, int s)
{
  float radius2 = 4.0 * h * h;
  float fs = float(s);
  float total = 0.0;
  ivec3 f_lo = ivec3(ceil((c - 2.0 * h / spacing + 0.5) * fs - 0.5));
  ivec3 f_hi = ivec3(floor((c + 2.0 * h / spacing + 0.5) * fs - 0.5));
  for (int k = f_lo.z; k <= f_hi.z; k++) {
    float dz = ((float(k) + 0.5) / fs - 0.5 - c.z) * spacing.z;
    for (int j = f_lo.y; j <= f_hi.y; j++) {
      float dy = ((float(j) + 0.5) / fs - 0.5 - c.y) * spacing.y;
      float rest = radius2 - dz * dz - dy * dy;
      if (rest <= 0.0) {
        continue;
      }
      float half_width = sqrt(rest) / spacing.x;
      int i0 = int(ceil((c.x - half_width + 0.5) * fs - 0.5));
      int i1 = int(floor((c.x + half_width + 0.5) * fs - 0.5));
      for (int i = i0; i <= i1; i++) {
        float dx = ((float(i) + 0.5) / fs - 0.5 - c.x) * spacing.x;
        total += sph_kernel(length(vec3(dx, dy, dz)) * inv_h);
      }
    }
  }
  return total / (fs * fs * fs);
}

/* s > 1: q times each voxel's mean W over its s^3 sub-points (voxel_weight) times factor,
 * deposited into the voxels of [lo, hi] (clipped to the grid) with a sub-point in the
 * support, row by row: a voxel's sub-points lie within sub_reach of its centre along each
 * axis. */
void deposit_subsamples(vec3 c, float h, float inv_h, int s, ivec3 lo, ivec3 hi, float factor, vec4 q)
{
  float radius2 = 4.0 * h * h;
  float sub_reach = 0.5 - 0.5 / float(s);
  for (int k = lo.z; k <= hi.z; k++) {
    float dz = max(abs(float(k) - c.z) - sub_reach, 0.0) * spacing.z;
    for (int j = lo.y; j <= hi.y; j++) {
      float dy = max(abs(float(j) - c.y) - sub_reach, 0.0) * spacing.y;
      float rest = radius2 - dz * dz - dy * dy;
      if (rest < 0.0) {
        continue;
      }
      float half_width = sqrt(rest) / spacing.x + sub_reach;
      int i0 = max(int(ceil(c.x - half_width)), lo.x), i1 = min(int(floor(c.x + half_width)), hi.x);
      for (int i = i0; i <= i1; i++) {
        float w = voxel_weight(vec3(i, j, k), c, inv_h, s);
        if (w > 0.0) {
          deposit(ivec3(i, j, k), w * factor, q);
        }
      }
    }
  }
}

void main()
{
  int id = dealt_item(); /* the particles dealt out to the driver's threads (dealt_lib.glsl) */
  if (id >= particle_count) {
    return;
  }
  ivec2 texel = ivec2(id % TEX_WIDTH, id / TEX_WIDTH);
  vec4 p = texelFetch(particle_tex, texel, 0);
  vec4 sample_info = texelFetch(sample_tex, texel, 0);
  vec4 q = texelFetch(quantity_tex, texel, 0);
  vec3 c = p.xyz;
  float h = p.w;
  int s = int(sample_info.x);
  bool explicit_norm = sample_info.y > 0.5;
  ivec3 centre_voxel = ivec3(floor(c + 0.5));
  if (h <= 0.0) {
    deposit_point_mass(centre_voxel, q);
    return;
  }
  if (s == 0) {
    deposit_box(c, h, q);
    return;
  }
  float inv_h = 1.0 / h;
  float h3 = h * h * h;
  /* Voxels with a sample (centre, or sub-point up to 1/2 - 1/(2s) away) in the support. */
  vec3 reach = 2.0 * h / spacing + (0.5 - 0.5 / float(s));
  ivec3 lo = ivec3(ceil(c - reach));
  ivec3 hi = ivec3(floor(c + reach));
  float factor = 1.0 / h3;
  if (explicit_norm) {
    /* Normalise over the whole (unclipped) footprint: every particle deposits its mass. */
    float total = s == 1 ? point_total(c, h, inv_h, lo, hi) : subsample_total(c, h, inv_h, s);
    if (total * voxel_volume <= POINT_MASS_FRACTION * h3) {
      deposit_point_mass(centre_voxel, q);
      return;
    }
    factor = 1.0 / (total * voxel_volume);
  }
  lo = max(lo, ivec3(0));
  hi = min(hi, grid_shape - 1);
  if (s == 1) {
    deposit_points(c, h, inv_h, lo, hi, factor, q);
  }
  else {
    deposit_subsamples(c, h, inv_h, s, lo, hi, factor, q);
  }
}
