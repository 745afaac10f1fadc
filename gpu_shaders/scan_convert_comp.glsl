/* Scan conversion of one kind of cell (CELL_TETRA, CELL_HEXAHEDRON or CELL_WEDGE), one
 * invocation per cell, in two passes over the voxels of the cell's bounding box whose
 * centres lie inside it (addon/scan_convert.py is the reference):
 *   OWNER_PASS: owner[v] = max(owner[v], 0xFFFFFFFF - cell id) (imageAtomicMax: the lowest
 *   cell index wins, 0 is "no owner") and the hit count;
 *   else: where owner[v] is this cell, out_q[v] = the cell's interpolation of field q.
 * corner_tex: 8 texels per cell (corner positions in voxel indices, field values in
 * value_tex alike); info_tex: cell id as two 16-bit halves. */

vec3 corner(int cell, int i)
{
  return texelFetch(corner_tex, ivec2((cell % TEX_WIDTH) * 8 + i, cell / TEX_WIDTH), 0).xyz;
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
/* d x / d r as a matrix (columns: derivative along each reference axis). */
mat3 jacobian(vec3 r, vec3 x[8])
{
  mat3 j = mat3(0.0);
#  if defined(CELL_HEXAHEDRON)
  for (int i = 0; i < 8; i++) {
    vec3 c = vec3((i == 1 || i == 2 || i == 5 || i == 6) ? 1.0 : -1.0,
                  (i == 2 || i == 3 || i == 6 || i == 7) ? 1.0 : -1.0,
                  (i >= 4) ? 1.0 : -1.0);
    vec3 f = 1.0 + r * c;
    j[0] += x[i] * (c.x * f.y * f.z * 0.125);
    j[1] += x[i] * (c.y * f.x * f.z * 0.125);
    j[2] += x[i] * (c.z * f.x * f.y * 0.125);
  }
#  else
  float lo = 0.5 * (1.0 - r.z), hi = 0.5 * (1.0 + r.z), t0 = 1.0 - r.x - r.y;
  j[0] = (x[1] - x[0]) * lo + (x[4] - x[3]) * hi;
  j[1] = (x[2] - x[0]) * lo + (x[5] - x[3]) * hi;
  j[2] = 0.5 * ((x[3] - x[0]) * t0 + (x[4] - x[1]) * r.x + (x[5] - x[2]) * r.y);
#  endif
  return j;
}
#endif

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

/* Reference coordinates of p; false when p is outside (or the inverse map failed). */
bool locate(vec3 p, vec3 x[8], float size, inout vec3 r)
{
#if defined(CELL_TETRA)
  mat3 t = mat3(x[1] - x[0], x[2] - x[0], x[3] - x[0]);
  r = inverse(t) * (p - x[0]);
  return r.x >= -INSIDE_EPS && r.y >= -INSIDE_EPS && r.z >= -INSIDE_EPS && r.x + r.y + r.z <= 1.0 + INSIDE_EPS;
#else
#  if defined(CELL_HEXAHEDRON)
  r = vec3(0.0);
#  else
  r = vec3(1.0 / 3.0, 1.0 / 3.0, 0.0);
#  endif
  /* Newton to a tight residual (float32 allows ~1e-7 of the cell size); whether the point
   * is located at all is judged on the final residual with a looser bound. */
  float residual_length = 1e30;
  for (int it = 0; it <= NEWTON_ITERATIONS; it++) {
    float n[8];
    shape(r, n);
    vec3 xr = vec3(0.0);
    for (int i = 0; i < NODES; i++) {
      xr += n[i] * x[i];
    }
    vec3 residual = xr - p;
    residual_length = length(residual);
    if (residual_length <= 1e-7 * size || it == NEWTON_ITERATIONS) {
      break;
    }
    mat3 j = jacobian(r, x);
    if (abs(determinant(j)) < 1e-30) {
      break;
    }
    r = clamp(r - inverse(j) * residual, vec3(-4.0), vec3(4.0));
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
  vec4 info = texelFetch(info_tex, ivec2(cell % TEX_WIDTH, cell / TEX_WIDTH), 0);
  uint id = 0xFFFFFFFFu - (uint(info.x) * 65536u + uint(info.y));
  vec3 x[8];
  vec3 lo = vec3(1e30), hi = vec3(-1e30);
  for (int i = 0; i < NODES; i++) {
    x[i] = corner(cell, i);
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
    corner_values[c] = texelFetch(value_tex, ivec2((cell % TEX_WIDTH) * 8 + c, cell / TEX_WIDTH), 0);
  }
#endif
  ivec3 vlo = max(ivec3(ceil(lo - 1e-6)), ivec3(0));
  ivec3 vhi = min(ivec3(floor(hi + 1e-6)), grid_shape - 1);
  int hits = 0;
  for (int k = vlo.z; k <= vhi.z; k++) {
    for (int j = vlo.y; j <= vhi.y; j++) {
      for (int i = vlo.x; i <= vhi.x; i++) {
        ivec3 v = ivec3(i, j, k);
        vec3 r;
#if !defined(OWNER_PASS)
        /* Only the voxels this cell owns (the owner pass located them): one cheap load
         * spares the inverse map everywhere else in the bounding box. */
        if (imageLoad(owner, v).x != id) {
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
        if (!locate(vec3(v) - base, x, size, r)) {
          continue;
        }
        hits++;
#if defined(OWNER_PASS)
        imageAtomicMax(owner, v, id);
#else
        float n[8];
        shape(r, n);
        vec4 value = vec4(0.0);
        for (int c = 0; c < NODES; c++) {
          value += n[c] * corner_values[c];
        }
        imageStore(out0, v, vec4(value.x));
#  if NQ > 1
        imageStore(out1, v, vec4(value.y));
#  endif
#  if NQ > 2
        imageStore(out2, v, vec4(value.z));
#  endif
#  if NQ > 3
        imageStore(out3, v, vec4(value.w));
#  endif
#endif
      }
    }
  }
#if defined(OWNER_PASS)
  imageStore(hit_count, ivec2(cell % TEX_WIDTH, cell / TEX_WIDTH), vec4(float(hits)));
#endif
}
