/* One slice quad, given in the volume's texture space. */
void main()
{
  tex_pos = pos;
  gl_Position = model_view_projection * vec4(pos, 1.0);
}
