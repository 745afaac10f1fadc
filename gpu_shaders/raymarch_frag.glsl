/* Front-to-back emission-absorption ray marching, post-classification.
 *
 * The ray is built and marched in texture space ([0, 1]^3, texel centres at
 * (i + 1/2) / n), so positions stay accurate far from the world origin.
 * Distances along the ray are converted to world units for the optical
 * depth: tau = sigma * ds_world, opacity = 1 - exp(-tau) (opacity
 * correction for the step length, computed without cancellation).
 * Each step samples the middle of its segment; the last segment is
 * shortened to end exactly at the box exit. */

float opacity_of(float tau)
{
  /* 1 - exp(-tau); the series avoids cancellation for tiny tau. */
  return (tau < 1e-4) ? tau * (1.0 - 0.5 * tau) : 1.0 - exp(-tau);
}

float safe_component(float x)
{
  return (abs(x) < 1e-20) ? 1e-20 : x;
}

void main()
{
  vec2 ndc = clip_pos.xy / clip_pos.w;
  vec4 near_h = params.ndc_to_tex * vec4(ndc, -1.0, 1.0);
  vec4 mid_h = params.ndc_to_tex * vec4(ndc, 0.0, 1.0);
  vec3 origin = near_h.xyz / near_h.w;
  vec3 dir = normalize(mid_h.xyz / mid_h.w - origin);

  /* Slab test against the unit cube; t = 0 is the near clip plane. */
  vec3 inv_dir = 1.0 / vec3(safe_component(dir.x), safe_component(dir.y), safe_component(dir.z));
  vec3 t_a = -origin * inv_dir;
  vec3 t_b = (vec3(1.0) - origin) * inv_dir;
  vec3 t_lo = min(t_a, t_b);
  vec3 t_hi = max(t_a, t_b);
  float t_enter = max(max(t_lo.x, t_lo.y), max(t_lo.z, 0.0));
  float t_exit = min(min(t_hi.x, t_hi.y), t_hi.z);
  if (t_exit <= t_enter) {
    discard;
  }

  float world_per_tex = length(mat3(params.tex_to_world) * dir);
  float ds = params.value_step.z / world_per_tex;
  int steps = int(min(ceil((t_exit - t_enter) / ds), float(MAX_STEPS)));

  vec3 radiance = vec3(0.0);
  float transmittance = 1.0;
  for (int i = 0; i < steps; i++) {
    float t = t_enter + float(i) * ds;
    float seg = min(ds, t_exit - t);
    vec3 p = origin + (t + 0.5 * seg) * dir;
    float value = texture(volume_tex, p).r;
#ifdef LOG_SCALE
    value = log(max(value, LOG_FLOOR)) * 0.43429448190325176; /* log10 */
#endif
    float u = clamp((value - params.value_step.x) * params.value_step.y, 0.0, 1.0);
    vec4 tf = texture(tf_lut, (u * float(LUT_SIZE - 1) + 0.5) / float(LUT_SIZE));
    float alpha = opacity_of(tf.a * seg * world_per_tex);
    radiance += transmittance * alpha * tf.rgb;
    transmittance *= 1.0 - alpha;
#ifdef EARLY_TERMINATION
    if (transmittance < params.value_step.w) {
      break;
    }
#endif
  }
  frag_color = vec4(radiance, 1.0 - transmittance);
}
