/* The lit preview's light-transmittance volume: one invocation per shadow voxel, marching
 * from the voxel's centre towards each light through the volume (texture space [0, 1]^3,
 * the ray-marcher's), its extinction from the TF; channel l holds exp(-tau) towards light l
 * (LIGHTS of them); with AMBIENT, ambient_pos and ambient_neg hold it towards the world's +x,
 * +y, +z and -x, -y, -z (the world's light, weighted by the phase when the view is known). Clip planes (CLIP_PLANES) cut the medium as they cut the view. The image
 * holds [i, j, k] with its axes reversed, as every VolViz 3D texture does.
 * core/raymarch_reference.py's single_scattering is the CPU reference. */

float sigma_at(vec3 q)
{
#ifdef CLIP_PLANES
  for (int c = 0; c < CLIP_PLANES; c++) {
    if (dot(params.clip[c].xyz, q) + params.clip[c].w < 0.0) {
      return 0.0;
    }
  }
#endif
  return tf_lookup(tf_normalised(textureLod(volume_tex, q.zyx, 0.0).r, params.value_step.xy)).a;
}

/* exp(-optical depth) from q along the texture-space direction d (any length) for at most
 * reach (texture units along the unit direction) or to the box's face. */
float transmittance_along(vec3 q, vec3 d, float reach)
{
  d = normalize(d);
  vec3 safe = vec3(abs(d.x) < 1e-20 ? 1e-20 : d.x, abs(d.y) < 1e-20 ? 1e-20 : d.y, abs(d.z) < 1e-20 ? 1e-20 : d.z);
  vec3 t_far = max(-q / safe, (vec3(1.0) - q) / safe);
  float t_exit = min(min(min(t_far.x, t_far.y), t_far.z), reach);
  float world_per_tex = length(mat3(params.tex_to_world) * d);
  float ds = params.value_step.z / world_per_tex;
  int steps = int(min(ceil(t_exit / ds), float(MAX_SHADOW_STEPS)));
  ds = t_exit / float(max(steps, 1));
  float ds_world = ds * world_per_tex;
  float tau = 0.0; /* optical depth; past 30 the light is gone (exp(-30) ~ 1e-13) */
  for (int i = 0; i < steps && tau < 30.0; i++) {
    tau += sigma_at(q + (float(i) + 0.5) * ds * d) * ds_world;
  }
  return exp(-tau);
}

void main()
{
  ivec3 size = imageSize(shadow_img);
  ivec3 texel = ivec3(gl_GlobalInvocationID);
  if (any(greaterThanEqual(texel, size))) {
    return;
  }
  vec3 q = (vec3(texel.zyx) + 0.5) / vec3(size.zyx);
  mat3 world_to_tex3 = mat3(params.world_to_tex);
  vec4 result = vec4(1.0);
  for (int l = 0; l < LIGHTS; l++) {
    vec4 light = params.light[l];
    if (light.w > 0.5) {
      /* A point light at light.xyz: march to it or to the box's face. */
      vec3 target = (params.world_to_tex * vec4(light.xyz, 1.0)).xyz;
      result[l] = transmittance_along(q, target - q, length(target - q));
    }
    else {
      /* A sun travelling along light.xyz: march against it. */
      result[l] = transmittance_along(q, world_to_tex3 * -light.xyz, 1e30);
    }
  }
#ifdef AMBIENT
  vec4 positive = vec4(1.0), negative = vec4(1.0);
  for (int a = 0; a < 3; a++) {
    vec3 axis = vec3(0.0);
    axis[a] = 1.0;
    positive[a] = transmittance_along(q, world_to_tex3 * axis, 1e30);
    negative[a] = transmittance_along(q, world_to_tex3 * -axis, 1e30);
  }
  imageStore(ambient_pos, texel, positive);
  imageStore(ambient_neg, texel, negative);
#endif
  imageStore(shadow_img, texel, result);
}
