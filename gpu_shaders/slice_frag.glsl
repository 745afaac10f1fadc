/* A slice through the volume, coloured by the transfer function's colour,
 * drawn with the slice opacity (premultiplied). 3D textures hold [i, j, k]
 * axes reversed; INTERPOLATE_STEPS blends two time steps, (1 - w) a + w b. */
void main()
{
  float value = texture(volume_tex, tex_pos.zyx).r;
#ifdef INTERPOLATE_STEPS
  value += slice_params.w * (texture(next_tex, tex_pos.zyx).r - value);
#endif
  float u = tf_normalised(value, slice_params.xy);
  frag_color = vec4(tf_lookup(u).rgb * slice_params.z, slice_params.z);
}
