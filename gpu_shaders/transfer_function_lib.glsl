/* The transfer-function lookup every VolViz fragment shader shares (prepended
 * to their sources): value -> normalised u (of log10 when LOG_SCALE is
 * defined, values below LOG_FLOOR mapping to u = 0) -> the LUT at texel
 * centres, (u (N - 1) + 1/2) / N. Needs the sampler tf_lut. */

float tf_normalised(float value, vec2 offset_scale)
{
#ifdef LOG_SCALE
  value = log(max(value, LOG_FLOOR)) * 0.43429448190325176; /* log10 */
#endif
  return clamp((value - offset_scale.x) * offset_scale.y, 0.0, 1.0);
}

vec4 tf_lookup(float u)
{
  return textureLod(tf_lut, (u * float(LUT_SIZE - 1) + 0.5) / float(LUT_SIZE), 0.0);
}
