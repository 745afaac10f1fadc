/* The render-target FE scan conversion, fragment stage: the voxel centre (pixel, slice)
 * located in the cell by the compute pass's inverse map; inside, the cell's interpolation
 * and its depth (the lowest cell id wins); every inside fragment counts a hit. */

void main()
{
  vec3 p = vec3(floor(gl_FragCoord.xy), float(slice)) - base_size.xyz;
  vec3 hull_n[FACES] = vec3[FACES](n0, n1, n2, n3, n4, n5);
  vec2 hull_range[FACES] = vec2[FACES](range01.xy, range01.zw, range23.xy, range23.zw, range45.xy, range45.zw);
  if (outside_hull(p, hull_n, hull_range)) {
    discard;
  }
  vec3 a[8] = vec3[8](a0, a1, a2, a3, a4, a5, a6, a7);
  vec3 unused[8];
  vec3 r = vec3(0.0);
  if (!locate(p, unused, a, base_size.w, r)) {
    discard;
  }
  int cell = int(cell_depth.y);
  imageAtomicAdd(hit_count, ivec2(cell % TEX_WIDTH, cell / TEX_WIDTH), 1u);
  float n[8];
  shape(r, n);
  int nodes[8] = int[8](nodes_a.x, nodes_a.y, nodes_a.z, nodes_a.w, nodes_b.x, nodes_b.y, nodes_b.z, nodes_b.w);
  vec4 value = texelFetch(cell_values_tex, ivec2(cell % TEX_WIDTH, cell / TEX_WIDTH), 0);
  for (int c = 0; c < 8; c++) {
    value += n[c] * texelFetch(point_values_tex, point_texel(nodes[c]), 0);
  }
  frag_color = vec4(value.xyz, 1.0);
  gl_FragDepth = cell_depth.x;
}
