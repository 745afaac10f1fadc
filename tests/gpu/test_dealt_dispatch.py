"""Dealing a dispatch's workgroups out to the driver's threads (gpu_shaders/dealt_dispatch.py):
every item of the dispatch is taken by exactly one invocation, for any thread count, and
each of the driver's contiguous runs holds blocks from the whole of the items' order."""

import numpy as np
import pytest

GROUP = 64
WIDTH = 8  # workgroups a dispatch row


def _taken(addon, workgroup_rows: int, runs: int) -> np.ndarray:
    """(items,) how many invocations took each item, and (items,) the workgroup that did."""
    import gpu

    dealt = addon.gpu_shaders.dealt_dispatch
    info = gpu.types.GPUShaderCreateInfo()
    info.image(0, "R32UI", "UINT_2D", "taken", qualifiers={"READ", "WRITE"})
    info.image(1, "R32UI", "UINT_2D", "by", qualifiers={"WRITE"})
    info.local_group_size(GROUP, 1, 1)
    dealt.declare(info)
    info.compute_source(
        addon.gpu_shaders.shader_library.source("dealt_lib.glsl")
        + """
void main()
{
  int item = dealt_item();
  ivec2 at = ivec2(item % (WIDTH * GROUP), item / (WIDTH * GROUP));
  imageAtomicAdd(taken, at, 1u);
  imageStore(by, at, uvec4(gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x));
}
""".replace("WIDTH", str(WIDTH)).replace("GROUP", str(GROUP))
    )
    shader = gpu.shader.create_from_info(info)
    size = (WIDTH * GROUP, workgroup_rows)
    taken = gpu.types.GPUTexture(size, format="R32UI")
    taken.clear(format="UINT", value=(0,))
    by = gpu.types.GPUTexture(size, format="R32UI")
    by.clear(format="UINT", value=(0,))
    shader.bind()
    shader.image("taken", taken)
    shader.image("by", by)
    dealt.bind(shader, WIDTH * workgroup_rows, runs)
    gpu.compute.dispatch(shader, WIDTH, workgroup_rows, 1)
    read = [np.asarray(t.read(), dtype=np.uint32).reshape(-1) for t in (taken, by)]
    return read[0], read[1]


@pytest.mark.gpu
@pytest.mark.parametrize("runs", [1, 2, 3, 7, 16])
@pytest.mark.parametrize("workgroup_rows", [1, 3, 10])
def test_every_item_is_taken_once_and_each_run_spans_the_items(addon, gpu_info, runs, workgroup_rows):
    taken, by = _taken(addon, workgroup_rows, runs)
    assert taken.tolist() == [1] * len(taken)  # a bijection: nothing dropped, nothing twice
    workgroups = WIDTH * workgroup_rows
    blocks = workgroups // addon.gpu_shaders.dealt_dispatch.DEAL_GROUPS
    per_run = addon.gpu_shaders.dealt_dispatch.blocks_per_run(workgroups, runs)
    items_of_block = addon.gpu_shaders.dealt_dispatch.DEAL_GROUPS * GROUP
    if runs > 1 and blocks >= 2 * runs:
        # Run t (the driver's thread t) took items from every part of their order: blocks
        # t, t + runs, ..., so its first and last items lie (per_run - 1) * runs blocks apart.
        for t in range(runs):
            first, last = t * per_run * 4, (t + 1) * per_run * 4 - 1  # its workgroups
            mine = np.flatnonzero((by >= first) & (by <= last))
            spread = (mine.max() - mine.min() + 1) // items_of_block
            assert spread == (per_run - 1) * runs + 1
    else:
        assert np.array_equal(by, np.repeat(np.arange(workgroups), GROUP))  # their own order
