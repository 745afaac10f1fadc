/* The cell math the FE scan conversion shaders share (prepended to their sources): node
 * numbers and point texels, shape functions, the map's polynomial coefficients, the
 * convex-hull slabs and the inverse map. One of CELL_TETRA, CELL_HEXAHEDRON, CELL_WEDGE. */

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

#if !defined(CELL_TETRA)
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

/* The slabs (normal, [lo, hi] of the corners' projections, widened) along each face normal. */
void hull_slabs(vec3 x[8], float size, out vec3 hull_n[FACES], out vec2 hull_range[FACES])
{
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
}

bool outside_hull(vec3 p, vec3 hull_n[FACES], vec2 hull_range[FACES])
{
  bool outside = false;
  for (int f = 0; f < FACES; f++) {
    float d = dot(hull_n[f], p);
    outside = outside || d < hull_range[f].x || d > hull_range[f].y;
  }
  return outside;
}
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

