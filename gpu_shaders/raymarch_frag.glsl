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
 * EARLY_TERMINATION, EMPTY_SKIP (composite, one isosurface, DVT), RANGE_SKIP (MIP, MinIP;
 * PROJECTION_BOUND: with a bound walked first),
 * SHADING (OUTPUT_NORMALS for tests), JITTER, CLIP_PLANES (a count), DEPTH_TEXTURE, LOG_SCALE,
 * PRE_CLASSIFICATION,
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

/* The stages of the march. main() runs them in order: ray_setup (the fragment's ray in
 * texture space, cut to what is marched), lighting_setup (the lightings' per-pixel values),
 * step_layout (the ray's steps), the mode's march (march_composite, march_projection,
 * march_average, march_surfaces, march_first_hit) and the mode's output (frag_color, and
 * gl_FragDepth in the first-hit modes: write_composite, write_projection, write_surfaces,
 * write_first_hit). */

/* One fragment's ray in texture space: its origin on the near clip plane (t = 0), its unit
 * direction, the reciprocals of its components (kept away from 0), and the stretch
 * [t_enter, t_exit] (texture units along dir) that is marched: inside the unit cube and
 * the clip planes, in front of opaque scene geometry. */
struct Ray {
  vec3 origin;
  vec3 dir;
  vec3 inv_dir;
  float t_enter;
  float t_exit;
};

/* A ray's steps: their length ds (texture units along the ray), where the first one
 * starts (t_first, before t_enter when jittered), how many there are, and the world length
 * of one texture unit along the ray. */
struct Steps {
  float ds;
  float t_first;
  int count;
  float world_per_tex;
};

/* One step: its start t and length seg (texture units along the ray, cut to
 * [t_enter, t_exit]), and its midpoint, where it samples: t_mid along the ray, p in
 * texture space. */
struct Step {
  float t;
  float seg;
  float t_mid;
  vec3 p;
};

#ifdef CLIP_PLANES
/* [t_enter, t_exit] cut to keep n.p + d >= 0 for every plane (given in texture space); a
 * ray parallel to a plane and outside it keeps nothing (t_exit = -1). */
void clip_to_planes(vec3 origin, vec3 dir, inout float t_enter, inout float t_exit)
{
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
}
#endif

/* The setup stage: this fragment's ray, cut to what is marched; the fragment is discarded
 * where nothing of it is left. */
Ray ray_setup()
{
  Ray ray;
  vec2 ndc = clip_pos.xy / clip_pos.w;
  vec4 near_h = params.ndc_to_tex * vec4(ndc, -1.0, 1.0);
  vec4 mid_h = params.ndc_to_tex * vec4(ndc, 0.0, 1.0);
  ray.origin = near_h.xyz / near_h.w;
  ray.dir = normalize(mid_h.xyz / mid_h.w - ray.origin);

  /* Slab test against the unit cube; t = 0 is the near clip plane. (ray_lib's cube_ray does
   * the same, but as a call it compiles to other roundings in some variants here, and the
   * variants' images must stay bit for bit equal.) */
  ray.inv_dir = 1.0 / vec3(safe_component(ray.dir.x), safe_component(ray.dir.y), safe_component(ray.dir.z));
  vec3 t_a = -ray.origin * ray.inv_dir;
  vec3 t_b = (vec3(1.0) - ray.origin) * ray.inv_dir;
  vec3 t_lo = min(t_a, t_b);
  vec3 t_hi = max(t_a, t_b);
  ray.t_enter = max(max(t_lo.x, t_lo.y), max(t_lo.z, 0.0));
  ray.t_exit = min(min(t_hi.x, t_hi.y), t_hi.z);

#ifdef CLIP_PLANES
  clip_to_planes(ray.origin, ray.dir, ray.t_enter, ray.t_exit);
#endif
#ifdef DEPTH_TEXTURE
  /* Opaque scene geometry ends the ray. */
  ray.t_exit = scene_exit(params.ndc_to_tex, ndc, ray.origin, ray.dir, ray.t_exit);
#endif
  if (ray.t_exit <= ray.t_enter) {
    discard;
  }
  return ray;
}

/* The lightings' per-pixel values (the globals beside lighting()): the direction towards
 * the eye, the world light's six phase weights, the matrix taking gradients to world. */
void lighting_setup(Ray ray)
{
#if defined(SHADED) || defined(LIT_LIGHTS)
  eye_dir = -normalize(mat3(params.tex_to_world) * ray.dir);
#endif
#if defined(LIT_LIGHTS) && defined(AMBIENT)
  ambient_weights();
#endif
#ifdef SHADED
  normal_matrix = transpose(inverse(mat3(params.tex_to_world)));
#endif
}

/* The ray's steps: the world step length (value_step.z) in texture units along the ray. */
Steps step_layout(Ray ray)
{
  Steps steps;
  steps.world_per_tex = length(mat3(params.tex_to_world) * ray.dir);
  /* A step so short that the ray would need more than MAX_STEPS is lengthened
   * to fit: the whole ray is always integrated. */
  steps.ds = max(params.value_step.z / steps.world_per_tex, (ray.t_exit - ray.t_enter) / float(MAX_STEPS - 2));
#ifdef JITTER
  /* The first step is shortened by a random fraction; the rest keep length ds. */
  steps.t_first = ray.t_enter - (1.0 - jitter_of(gl_FragCoord.xy)) * steps.ds;
#else
  steps.t_first = ray.t_enter;
#endif
  steps.count = int(min(ceil((ray.t_exit - steps.t_first) / steps.ds), float(MAX_STEPS)));
  return steps;
}

/* Step i covers [t_first + i ds, t_first + (i + 1) ds], cut to [t_enter, t_exit]. */
Step step_at(Ray ray, Steps steps, int i)
{
  Step at;
  at.t = max(steps.t_first + float(i) * steps.ds, ray.t_enter);
  at.seg = min(steps.t_first + float(i + 1) * steps.ds, ray.t_exit) - at.t;
  at.t_mid = at.t + 0.5 * at.seg;
  at.p = ray.origin + at.t_mid * ray.dir;
  return at;
}

#if defined(EMPTY_SKIP) || defined(RANGE_SKIP)
/* The brick holding texture point p (bricks.xyz = n / BRICK: brick b spans texture
 * [b, b + 1] / bricks.xyz). */
ivec3 brick_at(vec3 p)
{
  return clamp(ivec3(p * params.bricks.xyz), ivec3(0), ivec3(ceil(params.bricks.xyz)) - 1);
}

/* Where a jump from step i to t_out lands: the first step whose midpoint is past t_out
 * (the samples stay where they were), at least the next one. */
int first_step_past(Steps steps, int i, float t_out)
{
  return max(i + 1, int(ceil((t_out - steps.t_first) / steps.ds - 0.5)));
}
#endif

#ifdef EMPTY_SKIP
/* Entering a new brick (at's midpoint at or past brick_exit): look it up once. One the TF
 * makes transparent (or that stays below the threshold) contributes exactly nothing, nor
 * does any brick nearer to it than its skip distance d: true to jump past the cube of
 * bricks within d - 1 of it, t_out where the ray leaves that cube; else brick_exit becomes
 * where this, occupied, brick ends. */
bool skips_empty(Ray ray, Step at, inout float brick_exit, out float t_out)
{
  t_out = brick_exit;
  if (at.t_mid >= brick_exit) {
    ivec3 brick = brick_at(at.p);
    float skip = texelFetch(occupancy_tex, brick.zyx, 0).r;
    vec3 reach = vec3(max(skip - 1.0, 0.0));
    t_out = box_exit(ray.origin,
                     ray.inv_dir,
                     (vec3(brick) - reach) / params.bricks.xyz,
                     (vec3(brick + 1) + reach) / params.bricks.xyz);
    if (skip > 0.0) {
      return true;
    }
    brick_exit = t_out;
  }
  return false;
}
#endif

#ifdef RANGE_SKIP
/* MIP and MinIP, entering a new brick: true when its whole range (range_tex: min, max of
 * what its samples can read) cannot pass the projection so far, so it changes nothing
 * (t_out: where the ray leaves it; the image stays bit-identical); else brick_exit becomes
 * where it ends. Over a sparse volume's absent bricks (the background) this is most of the
 * ray. */
bool skips_range(Ray ray, Step at, float projected, float bound, inout float brick_exit, out float t_out)
{
  t_out = brick_exit;
  if (at.t_mid >= brick_exit) {
    ivec3 brick = brick_at(at.p);
    vec2 range = texelFetch(range_tex, brick.zyx, 0).rg;
    t_out = box_exit(ray.origin, ray.inv_dir, vec3(brick) / params.bricks.xyz, vec3(brick + 1) / params.bricks.xyz);
#  ifdef MODE_MIP
    bool unchanged = range.y <= projected || range.y < bound;
#  else
    bool unchanged = range.x >= projected || range.x > bound;
#  endif
    if (unchanged) {
      return true;
    }
    brick_exit = t_out;
  }
  return false;
}

/* What the projection reaches for sure, from the brick ranges alone: every brick holding a
 * step's midpoint gives the ray a sample within its range, so MIP's result is at least the
 * largest of their minima (MinIP's at most the smallest of their maxima). Walking them costs
 * a texel a brick; the march then passes over every brick whose whole range lies beyond the
 * bound (strictly, less a margin for the trilinear sum's rounding): none of its samples can
 * be the projection, which some sample of the bound's own brick reaches, so the image stays
 * bit-identical. Where rays cross a bright core, the dimmer bricks in front of it are not
 * sampled at all (range skipping alone samples every brick whose range passes the running
 * value: most of a smooth field's front half). With holes a brick's samples may all be
 * outside the field: no bound (nor without PROJECTION_BOUND, the benchmark's comparison). */
float projection_bound(Ray ray, Steps steps)
{
#  ifdef MODE_MIP
  float bound = -3.4e38;
#  else
  float bound = 3.4e38;
#  endif
#  if defined(PROJECTION_BOUND) && !defined(HOLES)
  int i = 0;
  while (i < steps.count) {
    Step at = step_at(ray, steps, i);
    ivec3 brick = brick_at(at.p);
    vec2 range = texelFetch(range_tex, brick.zyx, 0).rg;
#    ifdef MODE_MIP
    bound = max(bound, range.x);
#    else
    bound = min(bound, range.y);
#    endif
    float t_out = box_exit(
        ray.origin, ray.inv_dir, vec3(brick) / params.bricks.xyz, vec3(brick + 1) / params.bricks.xyz);
    i = first_step_past(steps, i, t_out);
  }
#    ifdef MODE_MIP
  bound -= 1e-5 * abs(bound);
#    else
  bound += 1e-5 * abs(bound);
#    endif
#  endif
  return bound;
}
#endif

/* The field's value at a step's midpoint p. With holes, of the field among its inside
 * voxels (inside_at), outside true where p is not in it: the composite makes those samples
 * transparent, MIP, MinIP and average leave them out, and for the surfaces they are below
 * every level (OUTSIDE_VALUE), so a hole's face closes a surface's solid. */
float step_value(vec3 p, out bool outside)
{
  float value = sample_volume(p);
  outside = false;
#ifdef HOLES
  float inside = inside_at(p);
  outside = inside < 0.5;
#  ifdef FIRST_HIT
  value = outside ? OUTSIDE_VALUE : value / inside;
#  else
  value = inside > 0.0 ? value / inside : 0.0;
#  endif
#endif
  return value;
}

#if defined(MODE_COMPOSITE)
#  ifdef PRE_INTEGRATION
/* A step's colour (premultiplied) and opacity, pre-integrated. A full step's from the table
 * of the TF integrated between the values at its ends (read there; the midpoint is not
 * sampled): u_front, the normalised value where it starts, is carried from the step before
 * while front_valid. A shortened first or last step's by the midpoint rule, as without
 * pre-integration. */
vec4 preintegrated_step(Ray ray, Steps steps, Step at, inout float u_front, inout bool front_valid)
{
  if (at.seg > 0.999 * steps.ds) {
    if (!front_valid) {
      u_front = normalised(sample_volume(ray.origin + at.t * ray.dir));
    }
    float u_back = normalised(sample_volume(ray.origin + (at.t + at.seg) * ray.dir));
    vec4 segment = texture(preint_tex, (vec2(u_front, u_back) * float(PREINT_SIZE - 1) + 0.5) / float(PREINT_SIZE));
    u_front = u_back;
    front_valid = true;
    return segment;
  }
  vec4 tf = classify(sample_volume(at.p));
  float alpha = opacity_of(tf.a * at.seg * steps.world_per_tex);
  front_valid = false;
  return vec4(alpha * tf.rgb, alpha);
}
#  else
/* A step's colour (premultiplied) and opacity from its midpoint's colour and extinction:
 * pre-classified (interpolated), post-classified (with holes, transparent outside the
 * field), or a label map's blend (classify_labels). The opacity for the step's world
 * length; with NO_OPACITY_CORRECTION, the naive scheme's: defined for a one-voxel step,
 * used for any step. */
vec4 classified_step(Steps steps, Step at)
{
#    ifdef PRE_CLASSIFICATION
  vec4 tf = texture(classified_tex, at.p.zyx); /* colour and extinction interpolated */
#    elif defined(HOLES)
  bool outside;
  vec4 tf = classify(step_value(at.p, outside));
  tf.a = outside ? 0.0 : tf.a;
#    elif defined(LABELS)
  vec4 tf = classify_labels(at.p);
#    else
  vec4 tf = classify(sample_volume(at.p));
#    endif
#    ifdef NO_OPACITY_CORRECTION
  float alpha = opacity_of(tf.a * params.mode_params.z);
#    else
  float alpha = opacity_of(tf.a * at.seg * steps.world_per_tex);
#    endif
  return vec4(alpha * tf.rgb, alpha);
}
#  endif

/* The composite: emission and absorption front to back, each step's contribution lit
 * (LIGHT). Returns the radiance (premultiplied RGB) and the transmittance left (A). */
vec4 march_composite(Ray ray, Steps steps)
{
  vec3 radiance = vec3(0.0);
  float transmittance = 1.0;
#  ifdef PRE_INTEGRATION
  float u_front = 0.0;
  bool front_valid = false; /* u_front holds the value where this step starts */
#  endif
#  ifdef EMPTY_SKIP
  float brick_exit = -1.0; /* where the current, occupied brick ends */
#  endif
  int i = 0;
#  ifdef EARLY_TERMINATION
  /* Early ray termination folded into the loop test: no extra branch per step. */
  while (i < steps.count && transmittance >= params.value_step.w) {
#  else
  while (i < steps.count) {
#  endif
    Step at = step_at(ray, steps, i);
#  ifdef EMPTY_SKIP
    float t_out;
    if (skips_empty(ray, at, brick_exit, t_out)) {
      i = first_step_past(steps, i, t_out);
#    ifdef PRE_INTEGRATION
      front_valid = false;
#    endif
      continue;
    }
#  endif
#  ifdef PRE_INTEGRATION
    vec4 rgba = preintegrated_step(ray, steps, at, u_front, front_valid);
#  else
    vec4 rgba = classified_step(steps, at);
#  endif
    radiance += transmittance * LIGHT(rgba.rgb, rgba.a, at.p, transmittance);
    transmittance *= 1.0 - rgba.a;
    i++;
  }
  return vec4(radiance, transmittance);
}

/* The composite's output: the radiance and alpha 1 - transmittance (premultiplied); shaded
 * with OUTPUT_NORMALS, for tests, the opacity-weighted mean of the samples' world normals in
 * place of the radiance. */
void write_composite(vec4 marched)
{
#  if defined(SHADED) && defined(OUTPUT_NORMALS)
  frag_color = vec4(length(normal_sum) > 0.0 ? normalize(normal_sum) : vec3(0.0), 1.0 - marched.a);
#  else
  frag_color = vec4(marched.rgb, 1.0 - marched.a);
#  endif
}

#elif defined(MODE_MIP) || defined(MODE_MINIP)
/* MIP's largest value along the ray, MinIP's smallest (with holes, of the samples inside
 * the field); the two differ in that one operation. */
float march_projection(Ray ray, Steps steps)
{
#  ifdef MODE_MIP
  float projected = -3.4e38;
#  else
  float projected = 3.4e38;
#  endif
#  ifdef RANGE_SKIP
  float brick_exit = -1.0; /* where the current brick ends */
  float bound = projection_bound(ray, steps);
#  endif
  /* The TF's colour stops changing where the normalised value clamps (at 1 for MIP, 0 for
   * MinIP, the other way round for a falling scale): a ray that reaches it is done. */
#  if defined(MODE_MIP) && !defined(LABELS)
  float saturated = params.value_step.y > 0.0 ? 1.0 : 0.0;
#  elif !defined(LABELS)
  float saturated = params.value_step.y > 0.0 ? 0.0 : 1.0;
#  endif
  int i = 0;
  while (i < steps.count) {
    Step at = step_at(ray, steps, i);
#  ifdef RANGE_SKIP
    float t_out;
    if (skips_range(ray, at, projected, bound, brick_exit, t_out)) {
      i = first_step_past(steps, i, t_out);
      continue;
    }
#  endif
    bool outside;
    float value = step_value(at.p, outside);
    if (!outside) {
#  ifdef MODE_MIP
      projected = max(projected, value);
#  else
      projected = min(projected, value);
#  endif
#  ifndef LABELS
      if (normalised(projected) == saturated) {
        break;
      }
#  endif
    }
    i++;
  }
  return projected;
}

#elif defined(MODE_AVERAGE)
/* The length-weighted mean value along the ray (with holes, over its stretches inside the
 * field). */
float march_average(Ray ray, Steps steps)
{
  float weighted = 0.0;
  float length_sum = 0.0;
  for (int i = 0; i < steps.count; i++) {
    Step at = step_at(ray, steps, i);
    bool outside;
    float value = step_value(at.p, outside);
    if (!outside) {
      weighted += value * at.seg;
      length_sum += at.seg;
    }
  }
  return weighted / max(length_sum, 1e-30);
}
#endif

#if defined(MODE_MIP) || defined(MODE_MINIP) || defined(MODE_AVERAGE)
/* A projection's output: the TF's colour of the projected value, opaque. */
void write_projection(float value)
{
  frag_color = vec4(classify(value).rgb, 1.0);
}
#endif

#ifdef FIRST_HIT
/* The field at p; with holes, OUTSIDE_VALUE outside it. */
float field_at(vec3 p)
{
#  ifdef HOLES
  return defined_value(p);
#  else
  return sample_volume(p);
#  endif
}

/* A first-hit mode's depth: the NDC depth, in [0, 1], of the hit (texture space). */
void write_depth(vec3 hit)
{
  vec4 hit_clip = model_view_projection * vec4(hit, 1.0);
  gl_FragDepth = clamp(0.5 * hit_clip.z / hit_clip.w + 0.5, 0.0, 1.0);
}
#endif

#if defined(FIRST_HIT) && defined(ISO_SURFACES)
/* Several surfaces composited front to back by their opacities: the radiance
 * (premultiplied), the transmittance left, and where the ray meets the first surface seen
 * (t_hit, texture units along it; < 0: none). */
struct Layers {
  vec3 radiance;
  float transmittance;
  float t_hit;
};

/* Surface s, met at t (on a hole's face: face), composited behind the layers so far. */
void add_layer(inout Layers layers, Ray ray, int s, float t, bool face)
{
  float a = params.iso_rgba[s].a;
  vec3 colour = shade_hit(ray.origin + t * ray.dir, ray.dir, params.iso_rgba[s].rgb, face);
  layers.radiance += layers.transmittance * a * colour;
  layers.transmittance *= 1.0 - a;
  if (layers.t_hit < 0.0) {
    layers.t_hit = t; /* the depth written: the first surface seen */
  }
}

/* The crossings between the samples (t_prev, v_prev) and (t_now, value), refined,
 * composited in the order the ray meets them. */
void add_crossings(inout Layers layers, Ray ray, float t_prev, float v_prev, float t_now, float value)
{
  float hit_t[ISO_SURFACES];
  int hit_s[ISO_SURFACES];
  int hits = 0;
  for (int s = 0; s < ISO_SURFACES; s++) {
    float level = params.iso[s].x;
    if ((v_prev < level) != (value < level) && params.iso_rgba[s].a > 0.0) {
      float th = refine_crossing(ray.origin, ray.dir, t_prev, v_prev, t_now, value, level);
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
    add_layer(layers, ray, hit_s[k], hit_t[k], face);
  }
}

/* Several isosurfaces (iso, iso_rgba): every crossing composited front to back by its
 * opacity, until the transmittance left is below 1e-4. */
Layers march_surfaces(Ray ray, Steps steps)
{
  Layers layers = Layers(vec3(0.0), 1.0, -1.0);
  float t_prev = ray.t_enter;
  float v_prev = field_at(ray.origin + ray.t_enter * ray.dir);
  for (int s = 0; s < ISO_SURFACES; s++) {
    if (v_prev >= params.iso[s].x && params.iso_rgba[s].a > 0.0) {
      /* The ray starts inside this surface: its cap at the entry, as the single surface's. */
      add_layer(layers, ray, s, ray.t_enter, false);
    }
  }
  for (int i = 0; i < steps.count; i++) {
    Step at = step_at(ray, steps, i);
    bool outside;
    float value = step_value(at.p, outside);
    add_crossings(layers, ray, t_prev, v_prev, at.t_mid, value);
    t_prev = at.t_mid;
    v_prev = value;
    if (layers.transmittance < 1e-4) {
      break;
    }
  }
  return layers;
}

/* The surfaces' output: their radiance and alpha (premultiplied), the first one's depth;
 * discarded where the ray meets none. */
void write_surfaces(Ray ray, Layers layers)
{
  if (layers.t_hit < 0.0) {
    discard;
  }
  write_depth(ray.origin + layers.t_hit * ray.dir);
  frag_color = vec4(layers.radiance, 1.0 - layers.transmittance);
}

#elif defined(FIRST_HIT)
/* Where a single surface (the level mode_params.x) may be along the ray: the last sample
 * below the level (t_lo, v_lo) and the first at or above it (t_hi, v_hi; t_hi < 0: none),
 * t in texture units along the ray. */
struct Bracket {
  float t_lo;
  float v_lo;
  float t_hi;
  float v_hi;
};

/* Isosurface and DVT: the march to the first sample at or above the level. */
Bracket march_first_hit(Ray ray, Steps steps, float iso)
{
  Bracket b = Bracket(ray.t_enter, field_at(ray.origin + ray.t_enter * ray.dir), -1.0, 0.0);
#  ifdef EMPTY_SKIP
  float brick_exit = -1.0; /* where the current, occupied brick ends */
#  endif
  int i = 0;
  while (i < steps.count) {
    Step at = step_at(ray, steps, i);
#  ifdef EMPTY_SKIP
    float t_out;
    if (skips_empty(ray, at, brick_exit, t_out)) {
      i = first_step_past(steps, i, t_out);
      b.t_lo = t_out; /* below the threshold: the brick's whole range is */
      b.v_lo = field_at(ray.origin + t_out * ray.dir);
      continue;
    }
#  endif
    bool outside;
    float value = step_value(at.p, outside);
    if (value >= iso) {
      b.t_hi = at.t_mid; /* refined after the march: no divergent work in it */
      b.v_hi = value;
      break;
    }
    b.t_lo = at.t_mid;
    b.v_lo = value;
    i++;
  }
  return b;
}

/* Where the ray meets the surface of a bracket that holds one (t_hi >= 0), texture units
 * along it: at the entry where the ray starts inside the surface; on a hole's face (face
 * true: the normal there is the mask's) where it enters the field above the level; else
 * refined between the last sample below and the first above: secant, then bisection. */
float refined_hit(Ray ray, Bracket b, float iso, out bool face)
{
  face = false;
  if (b.v_lo >= iso) {
    return ray.t_enter; /* the ray starts inside the surface */
  }
#  ifdef HOLES
  if (b.v_lo == OUTSIDE_VALUE) {
    face = true;
    return refine_face(ray.origin, ray.dir, b.t_lo, b.t_hi); /* entering the field above the level */
  }
#  endif
  for (int r = 0; r < 6; r++) {
    float t_mid = mix(b.t_lo, b.t_hi, clamp((iso - b.v_lo) / max(b.v_hi - b.v_lo, 1e-30), 0.05, 0.95));
    float v_mid = field_at(ray.origin + t_mid * ray.dir);
    if (v_mid >= iso) {
      b.t_hi = t_mid;
      b.v_hi = v_mid;
    }
    else {
      b.t_lo = t_mid;
      b.v_lo = v_mid;
    }
  }
  return mix(b.t_lo, b.t_hi, clamp((iso - b.v_lo) / max(b.v_hi - b.v_lo, 1e-30), 0.0, 1.0));
}

/* The single surface's output, met at t_hit (on a hole's face: face): its depth, and DVT's
 * distance (world units) from where the ray enters the volume to it, or the isosurface's
 * colour: the TF's at the level, flat or Phong-shaded with a headlight (OUTPUT_NORMALS,
 * for tests: its world unit normal). */
void write_first_hit(Ray ray, Steps steps, float iso, float t_hit, bool face)
{
  vec3 hit = ray.origin + t_hit * ray.dir;
  write_depth(hit);
#  if defined(MODE_DVT)
  frag_color = vec4(vec3((t_hit - ray.t_enter) * steps.world_per_tex), 1.0);
#  else
  vec3 base = classify(iso).rgb;
#    ifdef SHADING
  vec3 view_dir = -normalize(mat3(params.tex_to_world) * ray.dir);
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
}
#endif

void main()
{
  Ray ray = ray_setup();
  lighting_setup(ray);
  Steps steps = step_layout(ray);
#if defined(MODE_COMPOSITE)
  write_composite(march_composite(ray, steps));
#elif defined(MODE_MIP) || defined(MODE_MINIP)
  write_projection(march_projection(ray, steps));
#elif defined(MODE_AVERAGE)
  write_projection(march_average(ray, steps));
#elif defined(FIRST_HIT) && defined(ISO_SURFACES)
  write_surfaces(ray, march_surfaces(ray, steps));
#elif defined(FIRST_HIT)
  float iso = params.mode_params.x;
  Bracket bracket = march_first_hit(ray, steps, iso);
  if (bracket.t_hi < 0.0) {
    discard;
  }
  bool face; /* the hit is on a hole's face (its normal is the mask's) */
  float t_hit = refined_hit(ray, bracket, iso, face);
  write_first_hit(ray, steps, iso, t_hit, face);
#endif
}
