/* A slice through the volume, coloured by the transfer function's colour,
 * drawn with the slice opacity (premultiplied). */
void main()
{
  float value = texture(volume_tex, tex_pos).r;
#ifdef LOG_SCALE
  value = log(max(value, LOG_FLOOR)) * 0.43429448190325176;
#endif
  float u = clamp((value - slice_params.x) * slice_params.y, 0.0, 1.0);
  vec3 color = texture(tf_lut, (u * float(LUT_SIZE - 1) + 0.5) / float(LUT_SIZE)).rgb;
  frag_color = vec4(color * slice_params.z, slice_params.z);
}
