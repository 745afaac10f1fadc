/* Scan conversion of one kind of cell (CELL_TETRA, CELL_HEXAHEDRON or CELL_WEDGE), one
 * invocation per cell, in two passes over the voxels of the cell's bounding box whose
 * centres lie inside it (core/scan_convert.py is the reference):
 *   OWNER_PASS: owner[v] = max(owner[v], 0xFFFFFFFF - cell id) (imageAtomicMax: the lowest
 *   cell index wins, 0 is "no owner") and the hit count;
 *   else: where owner[v] is this cell, out_q[v] = the cell's interpolation of field q.
 * point_tex: one texel per mesh point (its position in voxel indices), point_values_tex
 * alike (up to four point fields); node_tex: 4 texels per cell, its 8 node numbers as 16-bit
 * halves (high halves in the first two texels, low in the last two); info_tex: per cell, the
 * cell id as two 16-bit halves; cell_values_tex: per cell, the cell fields (0 in the
 * channels of point fields, as point_values_tex is 0 in the channels of cell fields). */

void main()
{
  int cell = dealt_item(); /* the cells dealt out to the driver's threads (dealt_lib.glsl) */
  if (cell >= cell_count) {
    return;
  }
  ivec2 cell_texel = ivec2(cell % TEX_WIDTH, cell / TEX_WIDTH);
  vec4 info = texelFetch(info_tex, cell_texel, 0);
  uint id = 0xFFFFFFFFu - (uint(info.x) * 65536u + uint(info.y));
  vec4 node_hi[2], node_lo[2];
  for (int h = 0; h < 2; h++) {
    node_hi[h] = texelFetch(node_tex, ivec2(cell_texel.x * 4 + h, cell_texel.y), 0);
    node_lo[h] = texelFetch(node_tex, ivec2(cell_texel.x * 4 + 2 + h, cell_texel.y), 0);
  }
  int nodes[8];
  vec3 x[8];
  vec3 lo = vec3(1e30), hi = vec3(-1e30);
  for (int i = 0; i < NODES; i++) {
    nodes[i] = node_of(node_hi, node_lo, i);
    x[i] = texelFetch(point_tex, point_texel(nodes[i]), 0).xyz;
    lo = min(lo, x[i]);
    hi = max(hi, x[i]);
  }
  float size = length(hi - lo);
  /* Work relative to the first corner: float32 residuals of coordinates near 100 voxels
   * would otherwise be ~1e-5 voxel, above the Newton tolerance for small cells. */
  vec3 base = x[0];
  for (int i = 0; i < NODES; i++) {
    x[i] -= base;
  }
  vec3 a[8];
#if !defined(CELL_TETRA)
  map_coefficients(x, a);
#endif
#if defined(CELL_HEXAHEDRON)
  const vec3 r_start = vec3(0.0);
#else
  const vec3 r_start = vec3(1.0 / 3.0, 1.0 / 3.0, 0.0);
#endif
#if defined(OWNER_PASS) && !defined(CELL_TETRA)
  vec3 hull_n[FACES];
  vec2 hull_range[FACES];
  hull_slabs(x, size, hull_n, hull_range);
#endif
#if !defined(OWNER_PASS)
  vec4 corner_values[8]; /* fetched once per cell, not per voxel */
  for (int c = 0; c < NODES; c++) {
    corner_values[c] = texelFetch(point_values_tex, point_texel(nodes[c]), 0);
  }
  vec4 cell_values = texelFetch(cell_values_tex, cell_texel, 0);
#endif
  ivec3 vlo = max(ivec3(ceil(lo - 1e-6)), ivec3(0));
  ivec3 vhi = min(ivec3(floor(hi + 1e-6)), grid_shape - 1);
  int hits = 0;
  /* The images hold voxel [i, j, k] at texel (k, j, i): k innermost walks their rows. */
  for (int i = vlo.x; i <= vhi.x; i++) {
    for (int j = vlo.y; j <= vhi.y; j++) {
      for (int k = vlo.z; k <= vhi.z; k++) {
        ivec3 v = ivec3(i, j, k);
        ivec3 texel = ivec3(k, j, i);
        vec3 r = r_start;
#if !defined(OWNER_PASS)
        /* Only the voxels this cell owns (the owner pass located them): one cheap load
         * spares the inverse map everywhere else in the bounding box. */
        if (imageLoad(owner, texel).x != id) {
          continue;
        }
#endif
#if defined(OWNER_PASS) && !defined(CELL_TETRA)
        if (outside_hull(vec3(v) - base, hull_n, hull_range)) {
          continue;
        }
#endif
        if (!locate(vec3(v) - base, x, a, size, r)) {
          continue;
        }
        hits++;
#if defined(OWNER_PASS)
        imageAtomicMax(owner, texel, id);
#else
        float n[8];
        shape(r, n);
        vec4 value = cell_values;
        for (int c = 0; c < NODES; c++) {
          value += n[c] * corner_values[c];
        }
        imageStore(out0, texel, vec4(value.x));
#  if NQ > 1
        imageStore(out1, texel, vec4(value.y));
#  endif
#  if NQ > 2
        imageStore(out2, texel, vec4(value.z));
#  endif
#  if NQ > 3
        imageStore(out3, texel, vec4(value.w));
#  endif
#endif
      }
    }
  }
#if defined(OWNER_PASS)
  imageStore(hit_count, cell_texel, vec4(float(hits)));
#endif
}
