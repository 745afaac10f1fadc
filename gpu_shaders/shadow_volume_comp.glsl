/* The lit preview's light-transmittance volumes, in two compute passes over the shadow grid
 * (texture space [0, 1]^3, the ray-marcher's; images hold [i, j, k] with their axes reversed,
 * as every VolViz 3D texture does). core/lit_reference.py's single_scattering is the CPU
 * reference.
 *
 * SIGMA_PASS: each shadow voxel's mean extinction, from the TF at SUBSAMPLES^3 points spread
 * over its cell (the clip planes, CLIP_PLANES, cut the medium as they cut the view). Optical
 * depth is linear in the extinction, so the march below sees the same medium, at the shadow
 * grid's resolution, from a texture small enough to stay in cache.
 *
 * Otherwise (the shadow pass): from each shadow voxel's centre, the optical depth tau towards
 * each light (LIGHTS of them, one a channel of shadow_img), marching the mean extinction at
 * half a shadow voxel a step; with AMBIENT, towards the six faces of the box along its own
 * axes (ambient_pos: +i, +j, +k; ambient_neg: -i, -j, -k), summed voxel by voxel: the world's
 * light, six directions of the sphere whose phase weights the ray-marcher applies. The
 * volumes hold tau, not exp(-tau): tau varies smoothly along a light (linearly through a
 * homogeneous medium), so the ray-marcher's trilinear reads of it err far less than reads of
 * the transmittance, which falls exponentially across each voxel. */

#ifdef SIGMA_PASS
float sigma_at(vec3 q)
{
#  ifdef CLIP_PLANES
  for (int c = 0; c < CLIP_PLANES; c++) {
    if (dot(params.clip[c].xyz, q) + params.clip[c].w < 0.0) {
      return 0.0;
    }
  }
#  endif
  return tf_lookup(tf_normalised(textureLod(volume_tex, q.zyx, 0.0).r, params.value_step.xy)).a;
}

void main()
{
  ivec3 size = imageSize(sigma_img);
  ivec3 texel = ivec3(gl_GlobalInvocationID);
  if (any(greaterThanEqual(texel, size))) {
    return;
  }
  vec3 n = vec3(size.zyx);
  vec3 corner = vec3(texel.zyx);
  float sum = 0.0;
  for (int a = 0; a < SUBSAMPLES; a++) {
    for (int b = 0; b < SUBSAMPLES; b++) {
      for (int c = 0; c < SUBSAMPLES; c++) {
        sum += sigma_at((corner + (vec3(a, b, c) + 0.5) / float(SUBSAMPLES)) / n);
      }
    }
  }
  imageStore(sigma_img, texel, vec4(sum / float(SUBSAMPLES * SUBSAMPLES * SUBSAMPLES)));
}

#else
/* The optical depth from q along the texture-space direction d (any length) for at most
 * reach (texture units along the unit direction) or to the box's face. */
float optical_depth_along(vec3 q, vec3 d, float reach)
{
  d = normalize(d);
  vec3 safe = vec3(abs(d.x) < 1e-20 ? 1e-20 : d.x, abs(d.y) < 1e-20 ? 1e-20 : d.y, abs(d.z) < 1e-20 ? 1e-20 : d.z);
  vec3 t_far = max(-q / safe, (vec3(1.0) - q) / safe);
  float t_exit = min(min(min(t_far.x, t_far.y), t_far.z), reach);
  float world_per_tex = length(mat3(params.tex_to_world) * d);
  int steps = int(min(ceil(t_exit * world_per_tex / params.value_step.z), float(MAX_SHADOW_STEPS)));
  float ds = t_exit / float(max(steps, 1));
  float ds_world = ds * world_per_tex;
  float tau = 0.0; /* optical depth; past 30 the light is gone (exp(-30) ~ 1e-13) */
  for (int i = 0; i < steps && tau < 30.0; i++) {
    tau += textureLod(sigma_tex, (q + (float(i) + 0.5) * ds * d).zyx, 0.0).r * ds_world;
  }
  return tau;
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
  vec4 result = vec4(0.0);
  for (int l = 0; l < LIGHTS; l++) {
    vec4 light = params.light[l];
    if (light.w > 0.5) {
      /* A point light at light.xyz: march to it or to the box's face. */
      vec3 target = (params.world_to_tex * vec4(light.xyz, 1.0)).xyz;
      result[l] = optical_depth_along(q, target - q, length(target - q));
    }
    else {
      /* A sun travelling along light.xyz: march against it. */
      result[l] = optical_depth_along(q, world_to_tex3 * -light.xyz, 1e30);
    }
  }
  imageStore(shadow_img, texel, result);
#  ifdef AMBIENT
  /* Along each box axis a, the voxels between this one and each face, the own half each way:
   * tau = h_a (sum + sigma_here / 2), h_a one shadow voxel's world length along a. */
  ivec3 grid = size.zyx; /* voxels along i, j, k */
  ivec3 here = texel.zyx;
  vec4 positive = vec4(0.0), negative = vec4(0.0);
  for (int a = 0; a < 3; a++) {
    ivec3 step = ivec3(0);
    step[a] = 1;
    float h = length(params.tex_to_world[a].xyz) / float(grid[a]);
    float own = 0.5 * texelFetch(sigma_tex, here.zyx, 0).r;
    float below = 0.0, above = 0.0;
    for (int w = 0; w < here[a]; w++) {
      below += texelFetch(sigma_tex, (here + (w - here[a]) * step).zyx, 0).r;
    }
    for (int w = here[a] + 1; w < grid[a]; w++) {
      above += texelFetch(sigma_tex, (here + (w - here[a]) * step).zyx, 0).r;
    }
    positive[a] = h * (above + own);
    negative[a] = h * (below + own);
  }
  imageStore(ambient_pos, texel, positive);
  imageStore(ambient_neg, texel, negative);
#  endif
}
#endif
