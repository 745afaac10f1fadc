/* Proxy geometry: the volume's texture-space unit cube [0, 1]^3.
 * The clip-space position travels to the fragment stage so each fragment
 * can rebuild its own ray from its NDC position. */
void main()
{
  clip_pos = model_view_projection * vec4(pos, 1.0);
  gl_Position = clip_pos;
}
