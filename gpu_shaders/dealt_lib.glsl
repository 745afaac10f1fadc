/* The item (particle, cell) of this invocation when a dispatch's workgroups are dealt out
 * (gpu_shaders/dealt_dispatch.py): the driver's thread t takes the t-th of `runs`
 * contiguous stretches of the dispatch, and stretch t holds the items' blocks of
 * DEAL_GROUPS workgroups t, t + runs, t + 2 runs, ... of their own order. A bijection of
 * the dispatch's workgroups: blocks past runs * blocks_per_run stay where they are. The
 * dispatch is (x, y, 1) workgroups of gl_WorkGroupSize.x invocations, x a multiple of
 * DEAL_GROUPS. */
int dealt_item()
{
  int g = int(gl_WorkGroupID.y) * int(gl_NumWorkGroups.x) + int(gl_WorkGroupID.x);
  int block = g / DEAL_GROUPS, within = g % DEAL_GROUPS;
  if (block < runs * blocks_per_run) {
    block = (block % blocks_per_run) * runs + block / blocks_per_run;
  }
  return (block * DEAL_GROUPS + within) * int(gl_WorkGroupSize.x) + int(gl_LocalInvocationID.x);
}
