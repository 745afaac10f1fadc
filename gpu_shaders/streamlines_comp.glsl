/* Streamlines on the GPU, one invocation a seed: classic RK4 of dp/dt = v(p), with the step
 * doubling of core/streamlines.py (a step of h against two of h/2, their difference / 15 the
 * local error; the two half steps kept) or, with FIXED, one step of the given length. The
 * field is trilinear between grid vertices as the CPU reference reads it: eight texelFetch
 * reads of field_tex (RGBA32F, [i, j, k] with the axes reversed, as every VolViz 3D texture),
 * positions in index space (world_to_index applied to the seeds, index_to_world to the
 * lengths). A line ends as the reference's: leaving the box of vertices (its last point
 * inside), under min_speed, at max_length (the last step shortened onto it) or after
 * max_steps.
 *
 * points_img (max_steps + 1 wide, a row a seed): xyz the index-space point, w the arc length
 * (world) to it; speed_img: |v| there; ends_img (one texel a seed): x the point count, y the
 * end (0 box, 1 speed, 2 length, 3 steps). */

ivec3 grid_size()
{
  return textureSize(field_tex, 0).zyx;
}

vec3 fetch(ivec3 ijk)
{
  return texelFetch(field_tex, ijk.zyx, 0).xyz;
}

/* The field at index-space point q (clamped into the box), in world units per time. */
vec3 velocity(vec3 q)
{
  vec3 upper = vec3(grid_size() - 1);
  q = clamp(q, vec3(0.0), upper);
  ivec3 low = min(ivec3(q), max(grid_size() - 2, ivec3(0)));
  vec3 f = q - vec3(low);
  ivec3 hi = min(low + 1, grid_size() - 1);
  vec3 c00 = mix(fetch(ivec3(low.x, low.y, low.z)), fetch(ivec3(hi.x, low.y, low.z)), f.x);
  vec3 c10 = mix(fetch(ivec3(low.x, hi.y, low.z)), fetch(ivec3(hi.x, hi.y, low.z)), f.x);
  vec3 c01 = mix(fetch(ivec3(low.x, low.y, hi.z)), fetch(ivec3(hi.x, low.y, hi.z)), f.x);
  vec3 c11 = mix(fetch(ivec3(low.x, hi.y, hi.z)), fetch(ivec3(hi.x, hi.y, hi.z)), f.x);
  return mix(mix(c00, c10, f.y), mix(c01, c11, f.y), f.z);
}

bool inside(vec3 q)
{
  vec3 upper = vec3(grid_size() - 1);
  return all(greaterThanEqual(q, vec3(-1e-6))) && all(lessThanEqual(q, upper + 1e-6));
}

/* World velocity to index-space velocity. */
vec3 to_index(vec3 v)
{
  return mat3(params.world_to_index) * v;
}

/* One RK4 step of dt from q (index space); arc: the world length travelled (Simpson). */
vec3 rk4(vec3 q, float dt, out float arc)
{
  vec3 k1 = velocity(q);
  vec3 k2 = velocity(q + 0.5 * dt * to_index(k1));
  vec3 k3 = velocity(q + 0.5 * dt * to_index(k2));
  vec3 k4 = velocity(q + dt * to_index(k3));
  arc = dt / 6.0 * (length(k1) + 2.0 * length(k2) + 2.0 * length(k3) + length(k4));
  return q + dt / 6.0 * to_index(k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

void store(int seed, int n, vec3 q, float travelled, float speed)
{
  imageStore(points_img, ivec2(n, seed - seed_offset), vec4(q, travelled));
  imageStore(speed_img, ivec2(n, seed - seed_offset), vec4(speed));
}

void main()
{
  int seed = int(gl_GlobalInvocationID.x) + seed_offset;
  if (seed >= seed_count) {
    return;
  }
  vec3 q = (params.world_to_index * vec4(texelFetch(seed_tex, ivec2(seed % SEED_WIDTH, seed / SEED_WIDTH), 0).xyz, 1.0)).xyz;
  float tolerance = params.settings.x, step_length = params.settings.y, max_step = params.settings.z,
        min_step = params.settings.w;
  float max_length = params.limits.x, min_speed = params.limits.y;
  int max_steps = int(params.limits.z);
  float travelled = 0.0;
  store(seed, 0, q, 0.0, length(velocity(q)));
  int count = 1;
  int end = 0;
  if (!inside(q)) {
    imageStore(ends_img, ivec2(seed - seed_offset, 0), vec4(float(count), 0.0, 0.0, 0.0));
    return;
  }
  int steps = 0;
  while (true) {
    float speed = length(velocity(q));
    if (speed < min_speed) {
      end = 1;
      break;
    }
    if (steps >= max_steps) {
      end = 3;
      break;
    }
    float len = min(step_length, max_length - travelled);
    float dt = len / speed;
    vec3 next;
    float arc;
#ifdef FIXED
    next = rk4(q, dt, arc);
#else
    float arc_full, arc_first, arc_second;
    vec3 full = rk4(q, dt, arc_full);
    vec3 first = rk4(q, 0.5 * dt, arc_first);
    next = rk4(first, 0.5 * dt, arc_second);
    arc = arc_first + arc_second;
    /* The local error in world units: the index-space difference through index_to_world. */
    float error = length(mat3(params.index_to_world) * (next - full)) / 15.0;
    bool accept = error <= tolerance || step_length <= min_step;
    float grow = 0.9 * pow(tolerance / max(error, 1e-30), 0.2);
    step_length = clamp(step_length * clamp(grow, 0.2, 5.0), min_step, max_step);
    if (!accept) {
      steps++;
      continue;
    }
#endif
    steps++;
    if (!inside(next)) {
      end = 0;
      break;
    }
    travelled += arc;
    q = next;
    store(seed, count, q, travelled, length(velocity(q)));
    count++;
    if (travelled >= max_length * (1.0 - 1e-6)) {
      end = 2;
      break;
    }
  }
  imageStore(ends_img, ivec2(seed - seed_offset, 0), vec4(float(count), float(end), 0.0, 0.0));
}
