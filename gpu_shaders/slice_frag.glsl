/* A slice through the volume, coloured by the transfer function's colour,
 * drawn with the slice opacity (premultiplied). */
void main()
{
  float u = tf_normalised(texture(volume_tex, tex_pos.zyx).r, slice_params.xy);
  frag_color = vec4(tf_lookup(u).rgb * slice_params.z, slice_params.z);
}
