/* Overlapping volumes blended sample by sample (OVERLAP of them, 2..MAX_OVERLAP): one ray
 * through the world box that holds them all ("box space" [0, 1]^3), each step sampling every
 * volume over the part of the step inside its box, classified by that volume's own TF.
 * Optical depths add and the emitted colour is their weighted mean, c = sum(tau_i c_i) / tau
 * with tau = sum(sigma_i ds_i): alpha = 1 - exp(-tau), radiance += T alpha c, the
 * emission-absorption of the summed media (core/raymarch_reference.integrate_overlapping),
 * where drawing one volume after another would composite each whole volume over the next.
 * Effects: DEPTH_TEXTURE (opaque geometry ends the rays), CLIP_PLANES (each volume cut by its
 * own planes: where it is kept bounds its part of the ray, as its own pass's), HOLESk (volume
 * k's field is defined within its inside mask: interpolated among its inside voxels, no
 * medium outside, as its own pass's HOLES). */

/* A value to the TF's u: (v - offset) scale, of log10(v) where norm.z is 1. */
float normalised(float value, vec4 norm)
{
  if (norm.z > 0.5) {
    value = log(max(value, LOG_FLOOR)) * 0.43429448190325176;
  }
  return clamp((value - norm.x) * norm.y, 0.0, 1.0);
}

/* Volume K over the step [t, t + seg]: the part of the step inside its box, [a, b], adds
 * its optical depth sigma_K (b - a) and emission, sampled at that part's middle (a volume's
 * box face inside a step cuts the step as a single volume's own pass cuts its first and
 * last steps at its box). */
#define ADD_VOLUME(K, VOLUME, LUT) ADD_SAMPLE(K, LUT, textureLod(VOLUME, q.zyx, 0.0).r, 1.0)
/* With holes: sum(w a v) / sum(w a) among the inside voxels, none of the medium where the
 * interpolated mask is under 1/2. */
#define ADD_VOLUME_HOLES(K, VOLUME, LUT, INSIDE) \
  ADD_SAMPLE(K, LUT, textureLod(VOLUME, q.zyx, 0.0).r, textureLod(INSIDE, q.zyx, 0.0).r)
#define ADD_SAMPLE(K, LUT, RAW, INSIDE_AT) \
  { \
    float a = max(t, t_in[K]); \
    float b = min(t + seg, t_out[K]); \
    if (b > a) { \
      vec3 q = q_origin[K] + 0.5 * (a + b) * q_dir[K]; \
      float inside = INSIDE_AT; \
      if (inside >= 0.5) { \
        float u = normalised(RAW / inside, ov.norm[K]); \
        vec4 tf = textureLod(LUT, (u * float(LUT_SIZE - 1) + 0.5) / float(LUT_SIZE), 0.0); \
        float tau_k = tf.a * (b - a) * world_per_box; \
        tau += tau_k; \
        emitted += tau_k * tf.rgb; \
      } \
    } \
  }

void main()
{
  vec2 ndc = clip_pos.xy / clip_pos.w;
  vec3 origin, dir, inv_dir;
  float t_enter, t_exit;
  cube_ray(ov.ndc_to_box, ndc, origin, dir, inv_dir, t_enter, t_exit);
#ifdef DEPTH_TEXTURE
  t_exit = scene_exit(ov.ndc_to_box, ndc, origin, dir, t_exit); /* opaque scene geometry ends the ray */
#endif
  if (t_exit <= t_enter) {
    discard;
  }

  /* Each volume's ray in its texture space, q = q_origin + t q_dir, and where it is inside. */
  vec3 q_origin[OVERLAP], q_dir[OVERLAP];
  float t_in[OVERLAP], t_out[OVERLAP];
  for (int k = 0; k < OVERLAP; k++) {
    q_origin[k] = (ov.tex_from_box[k] * vec4(origin, 1.0)).xyz;
    q_dir[k] = mat3(ov.tex_from_box[k]) * dir;
    vec3 inv_q = 1.0 / vec3(safe_component(q_dir[k].x), safe_component(q_dir[k].y), safe_component(q_dir[k].z));
    vec3 q_a = -q_origin[k] * inv_q;
    vec3 q_b = (vec3(1.0) - q_origin[k]) * inv_q;
    vec3 q_lo = min(q_a, q_b);
    vec3 q_hi = max(q_a, q_b);
    t_in[k] = max(max(q_lo.x, q_lo.y), q_lo.z);
    t_out[k] = min(min(q_hi.x, q_hi.y), q_hi.z);
#ifdef CLIP_PLANES
    /* Keep n.q + d >= 0 for each of the volume's planes (in its texture space). */
    for (int c = 0; c < int(ov.clip_count[k]); c++) {
      vec4 plane = ov.clip[k * MAX_CLIP_PLANES + c];
      float along = dot(plane.xyz, q_dir[k]);
      float dist = dot(plane.xyz, q_origin[k]) + plane.w;
      if (abs(along) < 1e-20) {
        if (dist < 0.0) {
          t_out[k] = -1.0e30;
        }
      }
      else if (along > 0.0) {
        t_in[k] = max(t_in[k], -dist / along);
      }
      else {
        t_out[k] = min(t_out[k], -dist / along);
      }
    }
#endif
  }

  float world_per_box = length(mat3(ov.box_to_world) * dir);
  float ds = max(ov.step.x / world_per_box, (t_exit - t_enter) / float(MAX_STEPS - 2));
  int steps = int(min(ceil((t_exit - t_enter) / ds), float(MAX_STEPS)));
  vec3 radiance = vec3(0.0);
  float transmittance = 1.0;
  for (int i = 0; i < steps && transmittance >= ov.step.y; i++) {
    float t = t_enter + float(i) * ds;
    float seg = min(t + ds, t_exit) - t;
    float tau = 0.0;
    vec3 emitted = vec3(0.0);
#ifdef HOLES0
    ADD_VOLUME_HOLES(0, volume_tex0, tf_lut0, inside_tex0)
#else
    ADD_VOLUME(0, volume_tex0, tf_lut0)
#endif
#ifdef HOLES1
    ADD_VOLUME_HOLES(1, volume_tex1, tf_lut1, inside_tex1)
#else
    ADD_VOLUME(1, volume_tex1, tf_lut1)
#endif
#if OVERLAP > 2
#  ifdef HOLES2
    ADD_VOLUME_HOLES(2, volume_tex2, tf_lut2, inside_tex2)
#  else
    ADD_VOLUME(2, volume_tex2, tf_lut2)
#  endif
#endif
#if OVERLAP > 3
#  ifdef HOLES3
    ADD_VOLUME_HOLES(3, volume_tex3, tf_lut3, inside_tex3)
#  else
    ADD_VOLUME(3, volume_tex3, tf_lut3)
#  endif
#endif
    if (tau > 0.0) {
      float alpha = opacity_of(tau);
      radiance += transmittance * alpha * (emitted / tau);
      transmittance *= 1.0 - alpha;
    }
  }
  frag_color = vec4(radiance, 1.0 - transmittance);
}
