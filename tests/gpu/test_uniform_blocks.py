"""The shaders' uniform blocks: declared once, their GLSL structs and float offsets agree
with std140 (mat4 and vec4 members only, so nothing is padded)."""

import re

import numpy as np
import pytest

from volviz.gpu_shaders.overlap import OVERLAP_PARAMS
from volviz.gpu_shaders.raymarch import RAYMARCH_PARAMS
from volviz.gpu_shaders.shadow_volume import SHADOW_PARAMS
from volviz.gpu_shaders.uniform_block import Member, UniformBlock

BLOCKS = (RAYMARCH_PARAMS, OVERLAP_PARAMS, SHADOW_PARAMS)
FLOATS = {"mat4": 16, "vec4": 4}


@pytest.mark.parametrize("block", BLOCKS, ids=lambda b: b.struct)
def test_offsets_follow_the_glsl_struct_in_std140(block):
    # Each declaration of the struct, in order, starts where the ones before it end.
    declared = re.findall(r"^\s+(mat4|vec4) (\w+)(?:\[(\d+)\])?;", block.glsl(), re.MULTILINE)
    assert [name for _, name, _ in declared] == [m.name for m in block.members]
    at = 0
    for glsl_type, name, length in declared:
        assert block.offsets[name] == at
        at += FLOATS[glsl_type] * int(length or 1)
    assert block.floats == at
    assert block.glsl().startswith(f"\nstruct {block.struct} {{\n")


def test_the_raymarch_block_keeps_its_layout():
    # 2 mat4, 6 vec4, vec4[MAX_LIGHTS] twice, vec4[MAX_ISOSURFACES] twice, vec4[MAX_CLIP_PLANES].
    offsets = RAYMARCH_PARAMS.offsets
    assert (offsets["value_step"], offsets["world"], offsets["light"], offsets["iso"]) == (32, 52, 56, 80)
    assert (offsets["clip"], RAYMARCH_PARAMS.floats) == (112, 160)


def test_a_member_is_a_view_of_its_floats():
    block = UniformBlock("B", (Member("m", "mat4"), Member("v", "vec4"), Member("a", "vec4", 3)))
    values = block.zeros()
    block.member(values, "m")[:] = np.arange(16)
    block.member(values, "v")[:] = (16, 17, 18, 19)
    block.member(values, "a")[2] = (28, 29, 30, 31)
    assert values.dtype == np.float32 and values.shape == (32,)
    np.testing.assert_array_equal(values[:20], np.arange(20))
    np.testing.assert_array_equal(values[28:], (28, 29, 30, 31))
    assert block.member(values, "a").shape == (3, 4)


@pytest.mark.parametrize("member", [Member("f", "float"), Member("v", "vec3"), Member("a", "vec4", 0)])
def test_a_member_std140_would_pad_is_refused(member):
    with pytest.raises(ValueError, match="uniform block B"):
        UniformBlock("B", (Member("m", "mat4"), member))


def test_a_repeated_name_is_refused():
    with pytest.raises(ValueError, match="repeated"):
        UniformBlock("B", (Member("v", "vec4"), Member("v", "vec4")))
