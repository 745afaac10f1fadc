/* The render-target FE scan conversion (benchmarks/fe_slices_variant.py), vertex stage:
 * one instance per (cell, slice) pair, a quad over the cell's xy bounding box in the
 * slice. The cell's set-up (corners, map coefficients, hull slabs) runs here and reaches
 * the fragments as flat varyings. Hexahedra only. */

void main()
{
  int pair = first_pair + gl_InstanceID;
  vec4 pair_info = texelFetch(pair_tex, ivec2(pair % TEX_WIDTH, pair / TEX_WIDTH), 0);
  int cell = int(pair_info.x) * 65536 + int(pair_info.y);
  ivec2 cell_texel = ivec2(cell % TEX_WIDTH, cell / TEX_WIDTH);
  vec4 info = texelFetch(info_tex, cell_texel, 0);
  vec4 node_hi[2], node_lo[2];
  for (int h = 0; h < 2; h++) {
    node_hi[h] = texelFetch(node_tex, ivec2(cell_texel.x * 4 + h, cell_texel.y), 0);
    node_lo[h] = texelFetch(node_tex, ivec2(cell_texel.x * 4 + 2 + h, cell_texel.y), 0);
  }
  vec3 x[8];
  vec3 lo = vec3(1e30), hi = vec3(-1e30);
  for (int i = 0; i < 8; i++) {
    int node = node_of(node_hi, node_lo, i);
    x[i] = texelFetch(point_tex, point_texel(node), 0).xyz;
    lo = min(lo, x[i]);
    hi = max(hi, x[i]);
  }
  nodes_a = ivec4(node_of(node_hi, node_lo, 0), node_of(node_hi, node_lo, 1), node_of(node_hi, node_lo, 2),
                  node_of(node_hi, node_lo, 3));
  nodes_b = ivec4(node_of(node_hi, node_lo, 4), node_of(node_hi, node_lo, 5), node_of(node_hi, node_lo, 6),
                  node_of(node_hi, node_lo, 7));
  float size = length(hi - lo);
  vec3 base = x[0];
  for (int i = 0; i < 8; i++) {
    x[i] -= base;
  }
  vec3 a[8];
  map_coefficients(x, a);
  vec3 hull_n[FACES];
  vec2 hull_range[FACES];
  hull_slabs(x, size, hull_n, hull_range);
  a0 = a[0]; a1 = a[1]; a2 = a[2]; a3 = a[3]; a4 = a[4]; a5 = a[5]; a6 = a[6]; a7 = a[7];
  n0 = hull_n[0]; n1 = hull_n[1]; n2 = hull_n[2]; n3 = hull_n[3]; n4 = hull_n[4]; n5 = hull_n[5];
  range01 = vec4(hull_range[0], hull_range[1]);
  range23 = vec4(hull_range[2], hull_range[3]);
  range45 = vec4(hull_range[4], hull_range[5]);
  base_size = vec4(base, size);
  /* The lowest cell id wins the depth test: depth = id / 2^24 (exact below 2^24 cells). */
  cell_depth = vec2((info.x * 65536.0 + info.y) / 16777216.0, float(cell));
  ivec2 vlo = max(ivec2(ceil(lo.xy - 1e-6)), ivec2(0));
  ivec2 vhi = min(ivec2(floor(hi.xy + 1e-6)), grid_shape.xy - 1);
  /* Pixel i spans [i, i + 1] in window coordinates, its centre the voxel centre i. */
  vec2 corner = mix(vec2(vlo), vec2(vhi + 1), quad);
  if (any(lessThan(vhi, vlo))) {
    corner = vec2(vlo); /* nothing in this slice: a degenerate quad */
  }
  gl_Position = vec4(corner / vec2(grid_shape.xy) * 2.0 - 1.0, 0.0, 1.0);
}
