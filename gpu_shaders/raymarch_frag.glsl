/* The VolViz ray-marcher: one fragment, one ray, one mode.
 *
 * The ray is built and marched in texture space ([0, 1]^3, texel centres at
 * (i + 1/2) / n), so positions stay accurate far from the world origin.
 * Distances along the ray are converted to world units for the optical
 * depth: tau = sigma * ds_world, opacity = 1 - exp(-tau) (opacity
 * correction for the step length, computed without cancellation).
 * Step i covers [t_enter + i ds, t_enter + (i + 1) ds], shortened to end at
 * the exit, and samples its middle (post-classification through the LUT).
 *
 * Modes (exactly one is defined): MODE_COMPOSITE, MODE_MIP, MODE_MINIP,
 * MODE_AVERAGE, MODE_ISO, MODE_DVT. Effects, each compiled in only when on:
 * EARLY_TERMINATION, EMPTY_SKIP, RANGE_SKIP (MIP, MinIP), SHADING (OUTPUT_NORMALS for tests), JITTER,
 * CLIP_PLANES (a count), DEPTH_TEXTURE, LOG_SCALE, PRE_CLASSIFICATION,
 * PRE_INTEGRATION, INTERPOLATE_STEPS (two time steps blended), HOLES (composite, MIP, MinIP,
 * average, isosurfaces, DVT: a field interpolated within its inside mask), SPARSE (a brick atlas and its
 * index for a volume held as its stored bricks), and the composite's
 * lighting (core/lighting.py has the equations): SHADED (GRADIENT_TEXTURE,
 * GRADIENT_MODULATION, HEADLIGHT, OUTPUT_NORMALS) or LIT_LIGHTS (a count; AMBIENT). */

#if defined(MODE_ISO) || defined(MODE_DVT)
#  define FIRST_HIT
#endif

float normalised(float value)
{
  return tf_normalised(value, params.value_step.xy);
}

/* Voxels along i, j, k. */
vec3 grid_size()
{
#ifdef SPARSE
  return params.bricks.xyz * float(BRICK);
#else
  return vec3(textureSize(volume_tex, 0).zyx);
#endif
}

#ifdef LABELS
/* A label map: IDs sampled nearest-neighbour (never blended between IDs) and looked up in
 * the label table (one texel per ID: colour, extinction; 0 for background and hidden); the
 * composite blends the looked-up voxels (classify_labels). */
vec4 classify(float value)
{
  return texelFetch(tf_lut, clamp(int(value + 0.5), 0, textureSize(tf_lut, 0) - 1), 0);
}

float sample_volume(vec3 p)
{
  ivec3 size = textureSize(volume_tex, 0);
  ivec3 texel = clamp(ivec3(floor(p.zyx * vec3(size))), ivec3(0), size - ivec3(1));
  return texelFetch(volume_tex, texel, 0).r;
}

/* The composite's colour and extinction of a label map at p: the 8 voxels around it, each
 * ID looked up in the table, their extinction and emission (extinction x colour) blended
 * trilinearly (clamped at the faces). That is each label's mask interpolated, as Cycles
 * and EEVEE read the VDB's mask grids: no ID between two is ever looked up, and two
 * labels' colours meet over a voxel's width where the IDs' voxels do. */
vec4 classify_labels(vec3 p)
{
  ivec3 size = textureSize(volume_tex, 0);
  vec3 x = p.zyx * vec3(size) - 0.5;
  vec3 f = x - floor(x);
  ivec3 base = ivec3(floor(x));
  vec4 sum = vec4(0.0);
  for (int c = 0; c < 8; c++) {
    ivec3 corner = ivec3(c & 1, (c >> 1) & 1, c >> 2);
    vec3 w = mix(1.0 - f, f, vec3(corner));
    vec4 entry = classify(texelFetch(volume_tex, clamp(base + corner, ivec3(0), size - ivec3(1)), 0).r);
    sum += (w.x * w.y * w.z) * vec4(entry.rgb * entry.a, entry.a);
  }
  return vec4(sum.a > 0.0 ? sum.rgb / sum.a : vec3(0.0), sum.a);
}
#else
vec4 classify(float value)
{
  return tf_lookup(normalised(value));
}

#ifdef SPARSE
/* A sparse volume (core/sparse_volume.py): volume_tex is the atlas of stored bricks (BRICK + 1
 * voxels a side: a brick and the first voxel of the next), brick_index_tex each brick's slot
 * in it (-1: absent, every sample there is the background, mode_params.w). The position is
 * clamped to the voxel centres as a clamped dense texture reads it; the atlas's filtering
 * then reads the same two voxels along each axis as the dense texture would. */
float sample_volume(vec3 p)
{
  vec3 n = grid_size();
  vec3 x = clamp(p * n - 0.5, vec3(0.0), n - 1.0);
  ivec3 b = ivec3(x / float(BRICK));
  float slot = texelFetch(brick_index_tex, b.zyx, 0).r;
  if (slot < 0.0) {
    return params.mode_params.w;
  }
  ivec3 slots = textureSize(volume_tex, 0).zyx / (BRICK + 1);
  int s = int(slot);
  ivec3 a = ivec3(s % slots.x, (s / slots.x) % slots.y, s / (slots.x * slots.y));
  vec3 q = (vec3(a * (BRICK + 1)) + (x - float(BRICK) * vec3(b)) + 0.5) / vec3(slots * (BRICK + 1));
  return textureLod(volume_tex, q.zyx, 0.0).r;
}
#else
float sample_volume(vec3 p)
{
  /* 3D textures hold [i, j, k] axes reversed. */
#ifdef INTERPOLATE_STEPS
  /* Between two time steps: (1 - w) a + w b, as a baked in-between frame holds. */
  float a = textureLod(volume_tex, p.zyx, 0.0).r;
  return a + params.bricks.w * (textureLod(next_tex, p.zyx, 0.0).r - a);
#else
  return textureLod(volume_tex, p.zyx, 0.0).r;
#endif
}
#endif /* SPARSE */
#endif

#ifdef HOLES
/* A field defined on part of its box (an FE mesh with holes; inside_tex: 1 where it is, 0
 * elsewhere, the texture holding 0 there): interpolated among the inside voxels only,
 * sum(w a v) / sum(w a), so no ramp towards the holes' 0; a point is inside where the
 * interpolated mask reaches 1/2 (the faces between inside and outside voxels). */
float inside_at(vec3 p)
{
  return textureLod(inside_tex, p.zyx, 0.0).r;
}

/* Below every isosurface's level: outside the field, no surface's solid is. */
#  define OUTSIDE_VALUE -3.4e38

/* The field where it is defined, OUTSIDE_VALUE elsewhere: the solid of a surface is where
 * the field is defined and at or above its level, so the holes' faces close it. */
float defined_value(vec3 p)
{
  float inside = inside_at(p);
  return inside < 0.5 ? OUTSIDE_VALUE : sample_volume(p) / inside;
}

/* Where the ray crosses a hole's face (the mask's 1/2) between ta and tb, one inside and
 * one outside: secant steps on the mask kept inside the bracket, then its last secant. */
float refine_face(vec3 origin, vec3 dir, float ta, float tb)
{
  float ma = inside_at(origin + ta * dir) - 0.5;
  float mb = inside_at(origin + tb * dir) - 0.5;
  for (int r = 0; r < 6; r++) {
    float tm = mix(ta, tb, clamp(abs(mb - ma) < 1e-30 ? 0.5 : -ma / (mb - ma), 0.05, 0.95));
    float mm = inside_at(origin + tm * dir) - 0.5;
    if ((mm < 0.0) == (ma < 0.0)) {
      ta = tm;
      ma = mm;
    }
    else {
      tb = tm;
      mb = mm;
    }
  }
  return mix(ta, tb, clamp(abs(mb - ma) < 1e-30 ? 0.5 : -ma / (mb - ma), 0.0, 1.0));
}
#endif

#if defined(SHADING) || defined(SHADED)
#  ifdef HOLES
/* One axis of the gradient of the defined field: central where both neighbours are inside,
 * one-sided where one is (no difference across a hole's face), 0 where neither is. */
float defined_difference(vec3 p, vec3 step, float here)
{
  float ahead = defined_value(p + step), behind = defined_value(p - step);
  bool has_ahead = ahead > OUTSIDE_VALUE, has_behind = behind > OUTSIDE_VALUE;
  if (has_ahead && has_behind) {
    return 0.5 * (ahead - behind);
  }
  return has_ahead ? ahead - here : (has_behind ? here - behind : 0.0);
}
#  endif

/* Central differences one texel apart: the field's gradient with respect to texture
 * coordinates at p (the isosurfaces' normals and the shaded composite's); with holes, of
 * the field among its inside voxels. */
vec3 central_gradient(vec3 p)
{
  vec3 h = 1.0 / grid_size();
#  ifdef HOLES
  float inside_here = inside_at(p);
  float here = inside_here > 0.0 ? sample_volume(p) / inside_here : 0.0; /* at a face: the value beside it */
  return vec3(defined_difference(p, vec3(h.x, 0, 0), here),
              defined_difference(p, vec3(0, h.y, 0), here),
              defined_difference(p, vec3(0, 0, h.z), here)) /
         h;
#  else
  return vec3(sample_volume(p + vec3(h.x, 0, 0)) - sample_volume(p - vec3(h.x, 0, 0)),
              sample_volume(p + vec3(0, h.y, 0)) - sample_volume(p - vec3(0, h.y, 0)),
              sample_volume(p + vec3(0, 0, h.z)) - sample_volume(p - vec3(0, 0, h.z))) /
         (2.0 * h);
#  endif
}
#endif

#ifdef SHADING
/* An isosurface's world unit normal at a hit, taken to world space by M^-T, facing the eye
 * (view_dir, world, towards it): the field grows inwards, so the outward normal points down
 * the gradient; two-sided. */
vec3 surface_normal(vec3 hit, vec3 view_dir, bool face)
{
  vec3 gradient = central_gradient(hit);
#  ifdef HOLES
  if (face) {
    /* A hole's face closing the surface: its normal is the mask's. */
    vec3 h = 1.0 / grid_size();
    gradient = vec3(inside_at(hit + vec3(h.x, 0, 0)) - inside_at(hit - vec3(h.x, 0, 0)),
                    inside_at(hit + vec3(0, h.y, 0)) - inside_at(hit - vec3(0, h.y, 0)),
                    inside_at(hit + vec3(0, 0, h.z)) - inside_at(hit - vec3(0, 0, h.z)));
  }
#  endif
  vec3 normal = -normalize(transpose(inverse(mat3(params.tex_to_world))) * gradient);
  return dot(normal, view_dir) < 0.0 ? -normal : normal;
}

/* Phong with a headlight (the light comes from the eye): an isosurface's shaded colour. */
vec3 headlight_phong(vec3 base, vec3 normal, vec3 view_dir)
{
  float diffuse = max(dot(normal, view_dir), 0.0);
  float specular = pow(max(dot(reflect(-view_dir, normal), view_dir), 0.0), 32.0);
  return base * (0.15 + 0.75 * diffuse) + vec3(0.25 * specular);
}
#endif

/* Exit distance of the ray from the axis-aligned box [lo, hi]. */
float box_exit(vec3 origin, vec3 inv_dir, vec3 lo, vec3 hi)
{
  vec3 t_a = (lo - origin) * inv_dir;
  vec3 t_b = (hi - origin) * inv_dir;
  vec3 t_hi = max(t_a, t_b);
  return min(min(t_hi.x, t_hi.y), t_hi.z);
}

#ifdef JITTER
/* A per-pixel value in (0, 1]: integer hash of the pixel and the frame seed. */
float jitter_of(vec2 pixel)
{
  uint h = uint(pixel.x) * 1973u + uint(pixel.y) * 9277u + uint(params.mode_params.y) * 26699u;
  h = (h ^ (h >> 15)) * 0x2c1b3c6du;
  h = (h ^ (h >> 12)) * 0x297a2d39u;
  h ^= h >> 15;
  return (float(h >> 8) + 1.0) / 16777216.0;
}
#endif

#if defined(SHADED) || defined(LIT_LIGHTS)
vec3 eye_dir; /* world, from the sample towards the eye (the ray is straight: one per pixel) */
#endif

#ifdef SHADED
mat3 normal_matrix; /* texture-space gradients to world: (M^-1)^T */
#  ifdef OUTPUT_NORMALS
vec3 normal_sum = vec3(0.0);
#  endif

/* The field's gradient with respect to texture coordinates at p. */
vec3 gradient_at(vec3 p)
{
#  ifdef GRADIENT_TEXTURE
  return textureLod(gradient_tex, p.zyx, 0.0).xyz * params.light_dir.w;
#  else
  return central_gradient(p);
#  endif
}

/* A sample's premultiplied contribution (alpha c over the step) Blinn-Phong lit:
 * alpha c (ka + kd n.l) + alpha ks (n.h)^s, mixed in by the gradient's weight. */
vec3 lighting(vec3 contribution, float alpha, vec3 p, float weight)
{
  if (alpha <= 0.0) {
    return contribution; /* transparent here: no gradient */
  }
  vec3 g = normal_matrix * gradient_at(p);
  float magnitude = length(g);
  if (magnitude < 1e-30) {
    return contribution; /* no normal: unlit */
  }
  vec3 n = -g / magnitude; /* the field grows inwards: the outward normal points down it */
  if (dot(n, eye_dir) < 0.0) {
    n = -n; /* two-sided */
  }
#  ifdef OUTPUT_NORMALS
  normal_sum += weight * alpha * n;
#  endif
#  ifdef HEADLIGHT
  vec3 l = eye_dir;
#  else
  vec3 l = params.light_dir.xyz;
#  endif
  float diffuse = max(dot(n, l), 0.0);
  float specular = diffuse > 0.0 ? pow(max(dot(n, normalize(l + eye_dir)), 0.0), params.shade.w) : 0.0;
  vec3 shaded = contribution * (params.shade.x + params.shade.y * diffuse) + vec3(alpha * params.shade.z * specular);
#  ifdef GRADIENT_MODULATION
  /* Fully lit where the normalised value changes by GRADIENT_FULL_SPAN per smallest voxel. */
  float w = min(magnitude * params.mode_params.z * params.value_step.y / GRADIENT_FULL_SPAN, 1.0);
  return mix(contribution, shaded, w);
#  else
  return shaded;
#  endif
}
#endif

#ifdef LIT_LIGHTS
#  ifdef AMBIENT
vec3 ambient_w_pos, ambient_w_neg; /* the phase weights of the world's six directions (per pixel) */
#  endif

float henyey_greenstein(float cos_theta, float g)
{
  float d = 1.0 + g * g - 2.0 * g * cos_theta;
  return (1.0 - g * g) / (12.566370614359172 * d * sqrt(d));
}

/* A sample's premultiplied contribution (alpha a, a the albedo) times the light it
 * scatters towards the eye: sum_l E_l T_l p_HG + W T_ambient. */
vec3 lighting(vec3 contribution, float alpha, vec3 p, float weight)
{
  if (alpha <= 0.0) {
    return contribution; /* nothing scatters here: no fetches */
  }
  vec4 shadow = exp(-textureLod(shadow_tex, p.zyx, 0.0)); /* the volumes hold optical depths */
  vec3 world_p = (params.tex_to_world * vec4(p, 1.0)).xyz;
  vec3 in_scattered = vec3(0.0);
  for (int l = 0; l < LIT_LIGHTS; l++) {
    vec3 travel = params.light[l].xyz;
    vec3 irradiance = params.light_rgb[l].rgb;
    if (params.light[l].w > 0.5) {
      vec3 d = world_p - params.light[l].xyz;
      float r2 = max(dot(d, d), 1e-30);
      travel = d * inversesqrt(r2);
      irradiance /= r2;
    }
    in_scattered += irradiance * (shadow[l] * henyey_greenstein(dot(travel, eye_dir), params.world.w));
  }
#  ifdef AMBIENT
  /* The world's light from the six faces of the box, each direction weighted by the phase
   * towards the eye (ambient_weights): an unshadowed point gets W. */
  in_scattered += params.world.rgb * (dot(ambient_w_pos, exp(-textureLod(ambient_pos_tex, p.zyx, 0.0).rgb)) +
                                      dot(ambient_w_neg, exp(-textureLod(ambient_neg_tex, p.zyx, 0.0).rgb)));
#  endif
  return contribution * in_scattered;
}

#  ifdef AMBIENT
/* Light from the box's +a face travels along -a (a the box's axis in the world): its phase
 * towards the eye, the six normalised to sum 1. */
void ambient_weights()
{
  float total = 0.0;
  for (int a = 0; a < 3; a++) {
    vec3 axis = normalize(mat3(params.tex_to_world)[a]);
    ambient_w_pos[a] = henyey_greenstein(dot(-axis, eye_dir), params.world.w);
    ambient_w_neg[a] = henyey_greenstein(dot(axis, eye_dir), params.world.w);
    total += ambient_w_pos[a] + ambient_w_neg[a];
  }
  ambient_w_pos /= total;
  ambient_w_neg /= total;
}
#  endif
#endif

#ifdef ISO_SURFACES
/* Where the field crosses iso between (ta, va) and (tb, vb), either way: secant steps kept
 * inside the bracket, then the secant of the last bracket. */
float refine_crossing(vec3 origin, vec3 dir, float ta, float va, float tb, float vb, float iso)
{
#  ifdef HOLES
  if (va == OUTSIDE_VALUE || vb == OUTSIDE_VALUE) {
    return refine_face(origin, dir, ta, tb); /* the surface closed by a hole's face */
  }
#  endif
  for (int r = 0; r < 6; r++) {
    float span = vb - va;
    float tm = mix(ta, tb, clamp(abs(span) < 1e-30 ? 0.5 : (iso - va) / span, 0.05, 0.95));
#  ifdef HOLES
    float vm = defined_value(origin + tm * dir);
#  else
    float vm = sample_volume(origin + tm * dir);
#  endif
    if ((vm < iso) == (va < iso)) {
      ta = tm;
      va = vm;
    }
    else {
      tb = tm;
      vb = vm;
    }
  }
  float span = vb - va;
  return mix(ta, tb, clamp(abs(span) < 1e-30 ? 0.5 : (iso - va) / span, 0.0, 1.0));
}

/* A surface's colour at a hit: flat, or Phong-shaded with a headlight as the single surface. */
vec3 shade_hit(vec3 hit, vec3 dir, vec3 base, bool face)
{
#  ifdef SHADING
  vec3 view_dir = -normalize(mat3(params.tex_to_world) * dir);
  return headlight_phong(base, surface_normal(hit, view_dir, face), view_dir);
#  else
  return base;
#  endif
}
#endif

#if defined(SHADED) || defined(LIT_LIGHTS)
#  define LIGHT(contribution, alpha, p, weight) lighting(contribution, alpha, p, weight)
#else
#  define LIGHT(contribution, alpha, p, weight) (contribution)
#endif

void main()
{
  vec2 ndc = clip_pos.xy / clip_pos.w;
  vec4 near_h = params.ndc_to_tex * vec4(ndc, -1.0, 1.0);
  vec4 mid_h = params.ndc_to_tex * vec4(ndc, 0.0, 1.0);
  vec3 origin = near_h.xyz / near_h.w;
  vec3 dir = normalize(mid_h.xyz / mid_h.w - origin);

  /* Slab test against the unit cube; t = 0 is the near clip plane. (ray_lib's cube_ray does
   * the same, but as a call it compiles to other roundings in some variants here, and the
   * variants' images must stay bit for bit equal.) */
  vec3 inv_dir = 1.0 / vec3(safe_component(dir.x), safe_component(dir.y), safe_component(dir.z));
  vec3 t_a = -origin * inv_dir;
  vec3 t_b = (vec3(1.0) - origin) * inv_dir;
  vec3 t_lo = min(t_a, t_b);
  vec3 t_hi = max(t_a, t_b);
  float t_enter = max(max(t_lo.x, t_lo.y), max(t_lo.z, 0.0));
  float t_exit = min(min(t_hi.x, t_hi.y), t_hi.z);

#ifdef CLIP_PLANES
  /* Keep n.p + d >= 0 for every plane (given in texture space). */
  for (int c = 0; c < CLIP_PLANES; c++) {
    vec4 plane = params.clip[c];
    float along = dot(plane.xyz, dir);
    float dist = dot(plane.xyz, origin) + plane.w;
    if (abs(along) < 1e-20) {
      if (dist < 0.0) {
        t_exit = -1.0;
      }
    }
    else if (along > 0.0) {
      t_enter = max(t_enter, -dist / along);
    }
    else {
      t_exit = min(t_exit, -dist / along);
    }
  }
#endif

#ifdef DEPTH_TEXTURE
  t_exit = scene_exit(params.ndc_to_tex, ndc, origin, dir, t_exit); /* opaque scene geometry ends the ray */
#endif

  if (t_exit <= t_enter) {
    discard;
  }
#if defined(SHADED) || defined(LIT_LIGHTS)
  eye_dir = -normalize(mat3(params.tex_to_world) * dir);
#endif
#if defined(LIT_LIGHTS) && defined(AMBIENT)
  ambient_weights();
#endif
#ifdef SHADED
  normal_matrix = transpose(inverse(mat3(params.tex_to_world)));
#endif

  float world_per_tex = length(mat3(params.tex_to_world) * dir);
  /* A step so short that the ray would need more than MAX_STEPS is lengthened
   * to fit: the whole ray is always integrated. */
  float ds = max(params.value_step.z / world_per_tex, (t_exit - t_enter) / float(MAX_STEPS - 2));
#ifdef JITTER
  /* The first step is shortened by a random fraction; the rest keep length ds. */
  float t_first = t_enter - (1.0 - jitter_of(gl_FragCoord.xy)) * ds;
#else
  float t_first = t_enter;
#endif
  int steps = int(min(ceil((t_exit - t_first) / ds), float(MAX_STEPS)));

#if defined(MODE_COMPOSITE)
  vec3 radiance = vec3(0.0);
  float transmittance = 1.0;
#  ifdef PRE_INTEGRATION
  float u_front = 0.0;
  bool front_valid = false; /* u_front holds the value where this step starts */
#  endif
#elif defined(MODE_MIP)
  float projected = -3.4e38;
#elif defined(MODE_MINIP)
  float projected = 3.4e38;
#elif defined(MODE_AVERAGE)
  float weighted = 0.0;
  float length_sum = 0.0;
#elif defined(FIRST_HIT)
  float iso = params.mode_params.x;
  float t_prev = t_enter;
#  ifdef HOLES
  float v_prev = defined_value(origin + t_enter * dir);
#  else
  float v_prev = sample_volume(origin + t_enter * dir);
#  endif
  float t_hit = -1.0;
  float v_hit = 0.0;
#  ifdef ISO_SURFACES
  /* Several surfaces: every crossing composited front to back by its opacity. */
  vec3 radiance = vec3(0.0);
  float transmittance = 1.0;
  for (int s = 0; s < ISO_SURFACES; s++) {
    if (v_prev >= params.iso[s].x && params.iso_rgba[s].a > 0.0) {
      /* The ray starts inside this surface: its cap at the entry, as the single surface's. */
      float a = params.iso_rgba[s].a;
      radiance += transmittance * a * shade_hit(origin + t_enter * dir, dir, params.iso_rgba[s].rgb, false);
      transmittance *= 1.0 - a;
      t_hit = t_enter;
    }
  }
#  endif
#endif

#if defined(EMPTY_SKIP) || defined(RANGE_SKIP)
  float brick_exit = -1.0; /* where the current, occupied brick ends */
#endif
  int i = 0;
#if defined(MODE_COMPOSITE) && defined(EARLY_TERMINATION)
  /* Early ray termination folded into the loop test: no extra branch per step. */
  while (i < steps && transmittance >= params.value_step.w) {
#else
  while (i < steps) {
#endif
    float t = max(t_first + float(i) * ds, t_enter);
    float seg = min(t_first + float(i + 1) * ds, t_exit) - t;
    vec3 p = origin + (t + 0.5 * seg) * dir;
#ifdef EMPTY_SKIP
    /* Entering a new brick: look it up once. One the TF makes transparent (or
     * that stays below the threshold) contributes exactly nothing, nor does any
     * brick nearer to it than its skip distance d: jump to the first sample past
     * the cube of bricks within d - 1 of it (the samples stay where they were).
     * bricks.xyz = n / BRICK: brick b spans texture [b, b + 1] / bricks.xyz. */
    if (t + 0.5 * seg >= brick_exit) {
      ivec3 brick = clamp(ivec3(p * params.bricks.xyz), ivec3(0), ivec3(ceil(params.bricks.xyz)) - 1);
      float skip = texelFetch(occupancy_tex, brick.zyx, 0).r;
      vec3 reach = vec3(max(skip - 1.0, 0.0));
      float t_out = box_exit(
          origin, inv_dir, (vec3(brick) - reach) / params.bricks.xyz, (vec3(brick + 1) + reach) / params.bricks.xyz);
      if (skip > 0.0) {
        i = max(i + 1, int(ceil((t_out - t_first) / ds - 0.5)));
#  ifdef PRE_INTEGRATION
        front_valid = false;
#  endif
#  ifdef FIRST_HIT
        t_prev = t_out; /* below the threshold: the brick's whole range is */
#    ifdef HOLES
        v_prev = defined_value(origin + t_out * dir);
#    else
        v_prev = sample_volume(origin + t_out * dir);
#    endif
#  endif
        continue;
      }
      brick_exit = t_out;
    }
#endif
#ifdef RANGE_SKIP
    /* MIP and MinIP: a brick whose whole range (range_tex: min, max of what its samples can
     * read) cannot pass the projection so far changes nothing: jump to the first sample past
     * it (the samples stay where they were, so the image is bit-identical). Over a sparse
     * volume's absent bricks (the background) this is most of the ray. */
    if (t + 0.5 * seg >= brick_exit) {
      ivec3 brick = clamp(ivec3(p * params.bricks.xyz), ivec3(0), ivec3(ceil(params.bricks.xyz)) - 1);
      vec2 range = texelFetch(range_tex, brick.zyx, 0).rg;
      float t_out = box_exit(origin, inv_dir, vec3(brick) / params.bricks.xyz, vec3(brick + 1) / params.bricks.xyz);
#  ifdef MODE_MIP
      bool unchanged = range.y <= projected;
#  else
      bool unchanged = range.x >= projected;
#  endif
      if (unchanged) {
        i = max(i + 1, int(ceil((t_out - t_first) / ds - 0.5)));
        continue;
      }
      brick_exit = t_out;
    }
#endif
#if defined(MODE_COMPOSITE) && defined(PRE_INTEGRATION)
    if (seg > 0.999 * ds) {
      /* A full step: the table integrates the TF between the values at its ends
       * (read there; the midpoint is not sampled). */
      if (!front_valid) {
        u_front = normalised(sample_volume(origin + t * dir));
      }
      float u_back = normalised(sample_volume(origin + (t + seg) * dir));
      vec4 segment = texture(preint_tex, (vec2(u_front, u_back) * float(PREINT_SIZE - 1) + 0.5) /
                                             float(PREINT_SIZE));
      radiance += transmittance * LIGHT(segment.rgb, segment.a, p, transmittance);
      transmittance *= 1.0 - segment.a;
      u_front = u_back;
      front_valid = true;
    }
    else {
      /* A shortened first or last step: the midpoint rule, as without pre-integration. */
      vec4 tf = classify(sample_volume(p));
      float alpha = opacity_of(tf.a * seg * world_per_tex);
      radiance += transmittance * LIGHT(alpha * tf.rgb, alpha, p, transmittance);
      transmittance *= 1.0 - alpha;
      front_valid = false;
    }
#else
    float value = sample_volume(p);
#endif
#ifdef HOLES
    /* The field among its inside voxels (inside_at): the composite makes the samples outside
     * transparent; MIP, MinIP and average leave them out; for the surfaces they are below
     * every level (OUTSIDE_VALUE), so a hole's face closes a surface's solid. */
    float inside = inside_at(p);
    bool outside = inside < 0.5;
#  ifdef FIRST_HIT
    value = outside ? OUTSIDE_VALUE : value / inside;
#  else
    value = inside > 0.0 ? value / inside : 0.0;
#  endif
#endif
#if defined(MODE_COMPOSITE) && !defined(PRE_INTEGRATION)
#  ifdef PRE_CLASSIFICATION
    vec4 tf = texture(classified_tex, p.zyx); /* colour and extinction interpolated */
#  elif defined(HOLES)
    vec4 tf = classify(value);
    tf.a = outside ? 0.0 : tf.a;
#  elif defined(LABELS)
    vec4 tf = classify_labels(p);
#  else
    vec4 tf = classify(value);
#  endif
#  ifdef NO_OPACITY_CORRECTION
    /* The naive scheme: opacity defined for a one-voxel step, used for any step. */
    float alpha = opacity_of(tf.a * params.mode_params.z);
#  else
    float alpha = opacity_of(tf.a * seg * world_per_tex);
#  endif
    radiance += transmittance * LIGHT(alpha * tf.rgb, alpha, p, transmittance);
    transmittance *= 1.0 - alpha;
#elif defined(MODE_MIP)
#  ifdef HOLES
    if (!outside)
#  endif
    {
      projected = max(projected, value);
    }
#elif defined(MODE_MINIP)
#  ifdef HOLES
    if (!outside)
#  endif
    {
      projected = min(projected, value);
    }
#elif defined(MODE_AVERAGE)
#  ifdef HOLES
    if (!outside)
#  endif
    {
      weighted += value * seg;
      length_sum += seg;
    }
#elif defined(FIRST_HIT) && defined(ISO_SURFACES)
    /* The crossings of this step, refined, in the order the ray meets them. */
    float t_now = t + 0.5 * seg;
    float hit_t[ISO_SURFACES];
    int hit_s[ISO_SURFACES];
    int hits = 0;
    for (int s = 0; s < ISO_SURFACES; s++) {
      float level = params.iso[s].x;
      if ((v_prev < level) != (value < level) && params.iso_rgba[s].a > 0.0) {
        float th = refine_crossing(origin, dir, t_prev, v_prev, t_now, value, level);
        int k = hits++;
        while (k > 0 && hit_t[k - 1] > th) {
          hit_t[k] = hit_t[k - 1];
          hit_s[k] = hit_s[k - 1];
          k--;
        }
        hit_t[k] = th;
        hit_s[k] = s;
      }
    }
#  ifdef HOLES
    bool face = v_prev == OUTSIDE_VALUE || value == OUTSIDE_VALUE;
#  else
    bool face = false;
#  endif
    for (int k = 0; k < hits; k++) {
      float a = params.iso_rgba[hit_s[k]].a;
      radiance += transmittance * a * shade_hit(origin + hit_t[k] * dir, dir, params.iso_rgba[hit_s[k]].rgb, face);
      transmittance *= 1.0 - a;
      if (t_hit < 0.0) {
        t_hit = hit_t[k]; /* the depth written: the first surface seen */
      }
    }
    t_prev = t_now;
    v_prev = value;
    if (transmittance < 1e-4) {
      break;
    }
#elif defined(FIRST_HIT)
    if (value >= iso) {
      t_hit = t + 0.5 * seg; /* refined after the loop: no divergent work in it */
      v_hit = value;
      break;
    }
    t_prev = t + 0.5 * seg;
    v_prev = value;
#endif
    i++;
  }

#if defined(MODE_COMPOSITE) && defined(SHADED) && defined(OUTPUT_NORMALS)
  /* The opacity-weighted mean of the samples' world normals, for tests. */
  frag_color = vec4(length(normal_sum) > 0.0 ? normalize(normal_sum) : vec3(0.0), 1.0 - transmittance);
#elif defined(MODE_COMPOSITE)
  frag_color = vec4(radiance, 1.0 - transmittance);
#elif defined(MODE_MIP) || defined(MODE_MINIP)
  frag_color = vec4(classify(projected).rgb, 1.0);
#elif defined(MODE_AVERAGE)
  frag_color = vec4(classify(weighted / max(length_sum, 1e-30)).rgb, 1.0);
#elif defined(FIRST_HIT) && defined(ISO_SURFACES)
  if (t_hit < 0.0) {
    discard;
  }
  vec4 hit_clip = model_view_projection * vec4(origin + t_hit * dir, 1.0);
  gl_FragDepth = clamp(0.5 * hit_clip.z / hit_clip.w + 0.5, 0.0, 1.0);
  frag_color = vec4(radiance, 1.0 - transmittance);
#elif defined(FIRST_HIT)
  if (t_hit < 0.0) {
    discard;
  }
  bool face = false; /* the hit is on a hole's face (its normal is the mask's) */
  if (v_prev >= iso) {
    t_hit = t_enter; /* the ray starts inside the surface */
  }
#  ifdef HOLES
  else if (v_prev == OUTSIDE_VALUE) {
    t_hit = refine_face(origin, dir, t_prev, t_hit); /* entering the field above the level */
    face = true;
  }
#  endif
  else {
    /* Refine between the last sample below and the first above: secant, then bisection. */
    float t_lo_hit = t_prev, t_hi_hit = t_hit;
    float v_lo = v_prev, v_hi = v_hit;
    for (int r = 0; r < 6; r++) {
      float t_mid = mix(t_lo_hit, t_hi_hit, clamp((iso - v_lo) / max(v_hi - v_lo, 1e-30), 0.05, 0.95));
#  ifdef HOLES
      float v_mid = defined_value(origin + t_mid * dir);
#  else
      float v_mid = sample_volume(origin + t_mid * dir);
#  endif
      if (v_mid >= iso) {
        t_hi_hit = t_mid;
        v_hi = v_mid;
      }
      else {
        t_lo_hit = t_mid;
        v_lo = v_mid;
      }
    }
    t_hit = mix(t_lo_hit, t_hi_hit, clamp((iso - v_lo) / max(v_hi - v_lo, 1e-30), 0.0, 1.0));
  }
  vec3 hit = origin + t_hit * dir;
  vec4 hit_clip = model_view_projection * vec4(hit, 1.0);
  gl_FragDepth = clamp(0.5 * hit_clip.z / hit_clip.w + 0.5, 0.0, 1.0);
#  if defined(MODE_DVT)
  /* Distance (world units) from where the ray enters the volume to the surface. */
  frag_color = vec4(vec3((t_hit - t_enter) * world_per_tex), 1.0);
#  else
  vec3 base = classify(iso).rgb;
#    ifdef SHADING
  vec3 view_dir = -normalize(mat3(params.tex_to_world) * dir);
  vec3 normal = surface_normal(hit, view_dir, face);
#      ifdef OUTPUT_NORMALS
  frag_color = vec4(normal, 1.0); /* world-space unit normal, for tests */
#      else
  frag_color = vec4(headlight_phong(base, normal, view_dir), 1.0);
#      endif
#    else
  frag_color = vec4(base, 1.0);
#    endif
#  endif
#endif
}
