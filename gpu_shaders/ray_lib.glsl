/* What the ray-marching fragment shaders share (prepended to their sources): the optical
 * depth's opacity, and each fragment's ray through the unit cube of its proxy's space. */

float opacity_of(float tau)
{
  /* 1 - exp(-tau); the series avoids cancellation for tiny tau. */
  return (tau < 1e-4) ? tau * (1.0 - 0.5 * tau) : 1.0 - exp(-tau);
}

float safe_component(float x)
{
  return (abs(x) < 1e-20) ? 1e-20 : x;
}

/* The ray of the pixel at ``ndc`` in the space ``ndc_to_cube`` maps NDC to: its origin on
 * the near clip plane (t = 0), its unit direction, their reciprocal's components (kept away
 * from 0) and where it enters and leaves the unit cube [0, 1]^3 (t_enter >= 0). */
void cube_ray(mat4 ndc_to_cube, vec2 ndc, out vec3 origin, out vec3 dir, out vec3 inv_dir, out float t_enter,
              out float t_exit)
{
  vec4 near_h = ndc_to_cube * vec4(ndc, -1.0, 1.0);
  vec4 mid_h = ndc_to_cube * vec4(ndc, 0.0, 1.0);
  origin = near_h.xyz / near_h.w;
  dir = normalize(mid_h.xyz / mid_h.w - origin);
  inv_dir = 1.0 / vec3(safe_component(dir.x), safe_component(dir.y), safe_component(dir.z));
  vec3 t_a = -origin * inv_dir;
  vec3 t_b = (vec3(1.0) - origin) * inv_dir;
  vec3 t_lo = min(t_a, t_b);
  vec3 t_hi = max(t_a, t_b);
  t_enter = max(max(t_lo.x, t_lo.y), max(t_lo.z, 0.0));
  t_exit = min(min(t_hi.x, t_hi.y), t_hi.z);
}

#ifdef DEPTH_TEXTURE
/* The exit distance of the ray, shortened to where opaque scene geometry ends it (depth_tex:
 * the scene's NDC depth in [0, 1], 1 where nothing was drawn). */
float scene_exit(mat4 ndc_to_cube, vec2 ndc, vec3 origin, vec3 dir, float t_exit)
{
  float scene_depth = texelFetch(depth_tex, ivec2(gl_FragCoord.xy), 0).r;
  if (scene_depth >= 1.0) {
    return t_exit;
  }
  vec4 hit_h = ndc_to_cube * vec4(ndc, scene_depth * 2.0 - 1.0, 1.0);
  return min(t_exit, dot(hit_h.xyz / hit_h.w - origin, dir));
}
#endif
