/* Scan conversion of one kind of cell (CELL_TETRA, CELL_HEXAHEDRON or CELL_WEDGE), one
 * invocation per cell, in two passes over the voxels of the cell's bounding box whose
 * centres lie inside it (addon/scan_convert.py is the reference):
 *   OWNER_PASS: owner[v] = max(owner[v], 0xFFFFFFFF - cell id) (imageAtomicMax: the lowest
 *   cell index wins, 0 is "no owner") and the hit count;
 *   else: where owner[v] is this cell, out_q[v] = the cell's interpolation of field q.
 * point_tex: one texel per mesh point (its position in voxel indices), point_values_tex
 * alike (up to four point fields); node_tex: 4 texels per cell, its 8 node numbers as 16-bit
 * halves (high halves in the first two texels, low in the last two); info_tex: per cell, the
 * cell id as two 16-bit halves; cell_values_tex: per cell, the cell fields (0 in the
 * channels of point fields, as point_values_tex is 0 in the channels of cell fields). */

int node_of(vec4 hi[2], vec4 lo[2], int i)
{
  return int(hi[i >> 2][i & 3]) * 65536 + int(lo[i >> 2][i & 3]);
}

ivec2 point_texel(int node)
{
  return ivec2(node % POINT_WIDTH, node / POINT_WIDTH);
}

#if defined(CELL_TETRA)
#  define NODES 4
#elif defined(CELL_HEXAHEDRON)
#  define NODES 8
#else
#  define NODES 6
#endif

/* Shape functions at reference point r (tetra: r holds barycentric 1..3). */
void shape(vec3 r, out float n[8])
{
#if defined(CELL_TETRA)
  n[0] = 1.0 - r.x - r.y - r.z;
  n[1] = r.x;
  n[2] = r.y;
  n[3] = r.z;
#elif defined(CELL_HEXAHEDRON)
  for (int i = 0; i < 8; i++) {
    vec3 c = vec3((i == 1 || i == 2 || i == 5 || i == 6) ? 1.0 : -1.0,
                  (i == 2 || i == 3 || i == 6 || i == 7) ? 1.0 : -1.0,
                  (i >= 4) ? 1.0 : -1.0);
    n[i] = (1.0 + r.x * c.x) * (1.0 + r.y * c.y) * (1.0 + r.z * c.z) * 0.125;
  }
#else
  float lo = 0.5 * (1.0 - r.z), hi = 0.5 * (1.0 + r.z), t0 = 1.0 - r.x - r.y;
  n[0] = t0 * lo;
  n[1] = r.x * lo;
  n[2] = r.y * lo;
  n[3] = t0 * hi;
  n[4] = r.x * hi;
  n[5] = r.y * hi;
#endif
}

#if defined(OWNER_PASS) && !defined(CELL_TETRA)
/* Every point of a hexahedron or wedge is a convex combination of its corners (the shape
 * functions are non-negative inside the reference cell, whatever the corner positions), so
 * a point outside the slab of the corners' projections along any direction is outside the
 * cell: the owner pass tests the slabs along the face normals (diagonal cross products; a
 * triangle repeats its last corner) before the inverse map, widened by HULL_MARGIN. */
#  if defined(CELL_HEXAHEDRON)
#    define FACES 6
const ivec4 FACE_CORNERS[6] = ivec4[6](ivec4(0, 1, 2, 3), ivec4(4, 5, 6, 7), ivec4(0, 1, 5, 4),
                                       ivec4(1, 2, 6, 5), ivec4(2, 3, 7, 6), ivec4(3, 0, 4, 7));
#  else
#    define FACES 5
const ivec4 FACE_CORNERS[5] = ivec4[5](ivec4(0, 1, 2, 2), ivec4(3, 4, 5, 5), ivec4(0, 1, 4, 3),
                                       ivec4(1, 2, 5, 4), ivec4(2, 0, 3, 5));
#  endif
#endif

#if !defined(CELL_TETRA)
/* The map as a polynomial in the reference coordinates r = (u, v, w):
 *   x(r) = a0 + a1 u + a2 v + a3 w + a4 uv + a5 uw + a6 vw + a7 uvw
 * (a wedge has a4 = a7 = 0), so a Newton step costs a few FMAs. */
void map_coefficients(vec3 x[8], out vec3 a[8])
{
#  if defined(CELL_HEXAHEDRON)
  for (int m = 0; m < 8; m++) {
    a[m] = vec3(0.0);
  }
  for (int i = 0; i < 8; i++) {
    vec3 c = vec3((i == 1 || i == 2 || i == 5 || i == 6) ? 1.0 : -1.0,
                  (i == 2 || i == 3 || i == 6 || i == 7) ? 1.0 : -1.0,
                  (i >= 4) ? 1.0 : -1.0);
    vec3 xi = 0.125 * x[i];
    a[0] += xi;
    a[1] += c.x * xi;
    a[2] += c.y * xi;
    a[3] += c.z * xi;
    a[4] += (c.x * c.y) * xi;
    a[5] += (c.x * c.z) * xi;
    a[6] += (c.y * c.z) * xi;
    a[7] += (c.x * c.y * c.z) * xi;
  }
#  else
  vec3 bottom_u = x[1] - x[0], bottom_v = x[2] - x[0], top_u = x[4] - x[3], top_v = x[5] - x[3];
  a[0] = 0.5 * (x[0] + x[3]);
  a[1] = 0.5 * (bottom_u + top_u);
  a[2] = 0.5 * (bottom_v + top_v);
  a[3] = 0.5 * (x[3] - x[0]);
  a[4] = vec3(0.0);
  a[5] = 0.5 * (top_u - bottom_u);
  a[6] = 0.5 * (top_v - bottom_v);
  a[7] = vec3(0.0);
#  endif
}
#endif

/* Reference coordinates of p; false when p is outside (or the inverse map failed).
 * r comes in as the start of Newton's iteration (non-tetra cells). */
bool locate(vec3 p, vec3 x[8], vec3 a[8], float size, inout vec3 r)
{
#if defined(CELL_TETRA)
  mat3 t = mat3(x[1] - x[0], x[2] - x[0], x[3] - x[0]);
  r = inverse(t) * (p - x[0]);
  return r.x >= -INSIDE_EPS && r.y >= -INSIDE_EPS && r.z >= -INSIDE_EPS && r.x + r.y + r.z <= 1.0 + INSIDE_EPS;
#else
  /* Newton to a tight residual (float32 allows ~1e-7 of the cell size); whether the point
   * is located at all is judged on the final residual with a looser bound. The step solves
   * J d = residual by Cramer's rule (the rows of J^-1 are the columns' cross products). */
  float residual_length = 1e30;
  vec3 q = a[0] - p;
  for (int it = 0; it <= NEWTON_ITERATIONS; it++) {
    float uv = r.x * r.y, uw = r.x * r.z, vw = r.y * r.z;
    vec3 residual = q + r.x * a[1] + r.y * a[2] + r.z * a[3] + uv * a[4] + uw * a[5] + vw * a[6] + (uv * r.z) * a[7];
    residual_length = length(residual);
    if (residual_length <= 1e-7 * size || it == NEWTON_ITERATIONS) {
      break;
    }
    vec3 j0 = a[1] + r.y * a[4] + r.z * a[5] + vw * a[7];
    vec3 j1 = a[2] + r.x * a[4] + r.z * a[6] + uw * a[7];
    vec3 j2 = a[3] + r.x * a[5] + r.y * a[6] + uv * a[7];
    vec3 c12 = cross(j1, j2);
    float det = dot(j0, c12);
    if (abs(det) < 1e-30) {
      break;
    }
    vec3 d = vec3(dot(c12, residual), dot(cross(j2, j0), residual), dot(cross(j0, j1), residual)) / det;
    r = clamp(r - d, vec3(-4.0), vec3(4.0));
  }
  if (residual_length > NEWTON_TOLERANCE * size) {
    return false;
  }
#  if defined(CELL_HEXAHEDRON)
  return all(lessThanEqual(abs(r), vec3(1.0 + INSIDE_EPS)));
#  else
  return r.x >= -INSIDE_EPS && r.y >= -INSIDE_EPS && r.x + r.y <= 1.0 + INSIDE_EPS && abs(r.z) <= 1.0 + INSIDE_EPS;
#  endif
#endif
}

void main()
{
  int cell = int(gl_GlobalInvocationID.y) * TEX_WIDTH + int(gl_GlobalInvocationID.x);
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
  for (int f = 0; f < FACES; f++) {
    ivec4 c = FACE_CORNERS[f];
    vec3 n = cross(x[c.z] - x[c.x], x[c.w] - x[c.y]);
    float d_lo = 1e30, d_hi = -1e30;
    for (int i = 0; i < NODES; i++) {
      float d = dot(n, x[i]);
      d_lo = min(d_lo, d);
      d_hi = max(d_hi, d);
    }
    float margin = HULL_MARGIN * length(n) * size;
    hull_n[f] = n;
    hull_range[f] = vec2(d_lo - margin, d_hi + margin);
  }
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
        bool outside_hull = false;
        for (int f = 0; f < FACES; f++) {
          float d = dot(hull_n[f], vec3(v) - base);
          outside_hull = outside_hull || d < hull_range[f].x || d > hull_range[f].y;
        }
        if (outside_hull) {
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
