"""Overlapping volumes blended sample by sample along one ray (``overlap_frag.glsl``).

Two fields of one simulation, CT with PET: drawn one after another, each volume is
composited whole over the next, so where they overlap the nearer one hides the other by
its whole depth, not by what lies in front of each sample. Volumes whose boxes overlap and
that draw the plain emission-absorption composite, each cut by its own clip planes or not,
each with holes (an inside mask) or not, are drawn together, up to MAX_OVERLAP, in one pass
through the world box that holds them all (the other effects a volume may have are its own:
lighting, pre-integration, a label map, a sparse atlas... keep it on its own pass).
"""

from __future__ import annotations

import numpy as np

from ..core.label_maps import LabelTable
from ..core.preview_settings import MAX_CLIP_PLANES
from .ray_proxy import cube_batch, gpu_matrix, proxy_shader_info, texture_planes
from .shader_library import compiled, source
from .uniform_block import Member, UniformBlock

MAX_OVERLAP = 4
# The pass's parameters in one uniform block (the shader's ``ov``).
OVERLAP_PARAMS = UniformBlock(
    "OverlapParams",
    (
        Member("ndc_to_box", "mat4"),
        Member("box_to_world", "mat4"),
        Member("step", "vec4", comment="step (world), early-termination threshold"),
        Member("tex_from_box", "mat4", MAX_OVERLAP, "each volume's texture space from box space"),
        Member("norm", "vec4", MAX_OVERLAP, "each TF's offset, scale, log scale (1 or 0)"),
        Member("clip", "vec4", MAX_OVERLAP * MAX_CLIP_PLANES, "volume k's planes from k MAX_CLIP_PLANES on (texture)"),
        Member("clip_count", "vec4", comment="how many each volume has"),
    ),
)


def fusable(item) -> bool:
    """Whether a (resources, object_to_world, settings) item may share a pass: the plain
    composite, no effect of its own but its clip planes."""
    resources, _, settings = item
    return (
        settings.mode == "composite"
        and settings.shaded is None
        and settings.lit is None
        and not settings.pre_integration
        and not settings.pre_classification
        and settings.opacity_correction
        and not settings.jitter
        and not isinstance(resources.tf, LabelTable)
        and not resources.sparse
        and resources.next_tex is None
    )


def world_box(item) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi): the world axis-aligned box of an item's volume box."""
    resources, object_to_world, _ = item
    cube = np.array([[x, y, z, 1.0] for x in (0, 1) for y in (0, 1) for z in (0, 1)])
    corners = (cube @ (np.asarray(object_to_world) @ resources.volume.unit_box_to_world()).T)[:, :3]
    return corners.min(axis=0), corners.max(axis=0)


def groups(items) -> list[list]:
    """The items as draw groups: fusable items whose world boxes overlap (transitively)
    together, when 2..MAX_OVERLAP of them; every other item alone."""
    boxes = [world_box(item) for item in items]
    parent = list(range(len(items)))

    def root(k):
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    candidates = [k for k, item in enumerate(items) if fusable(item)]
    for a in candidates:
        for b in candidates:
            if a < b and np.all(boxes[a][0] < boxes[b][1]) and np.all(boxes[b][0] < boxes[a][1]):
                parent[root(a)] = root(b)
    members: dict[int, list] = {}
    for k in range(len(items)):
        members.setdefault(root(k), []).append(k)
    out = []
    for ks in members.values():
        if 2 <= len(ks) <= MAX_OVERLAP:
            out.append([items[k] for k in ks])
        else:
            out.extend([items[k]] for k in ks)
    return out


def shader_for(count: int, depth: bool, clip: bool = False, holes: tuple = ()):
    """The pass for ``count`` volumes; ``holes``: the numbers of those with an inside mask."""
    defines = (("OVERLAP", str(count)),) + ((("DEPTH_TEXTURE", "1"),) if depth else ())
    defines += (("CLIP_PLANES", "1"), ("MAX_CLIP_PLANES", str(MAX_CLIP_PLANES))) if clip else ()
    defines += tuple((f"HOLES{k}", "1") for k in holes)
    return compiled("overlap", defines, lambda: _overlap_info(defines, count))


def _overlap_info(defines, count: int):
    info = proxy_shader_info("overlap")
    info.typedef_source(OVERLAP_PARAMS.glsl())
    info.uniform_buf(0, "OverlapParams", "ov")
    for k in range(count):
        info.sampler(2 * k, "FLOAT_3D", f"volume_tex{k}")
        info.sampler(2 * k + 1, "FLOAT_1D", f"tf_lut{k}")
        if any(key == f"HOLES{k}" for key, _ in defines):
            info.sampler(2 * MAX_OVERLAP + 1 + k, "FLOAT_3D", f"inside_tex{k}")
    if any(key == "DEPTH_TEXTURE" for key, _ in defines):
        info.sampler(2 * MAX_OVERLAP, "FLOAT_2D", "depth_tex")
    for name, value in defines:
        info.define(name, value)
    info.fragment_source(source("ray_lib.glsl") + source("overlap_frag.glsl"))
    return info


def union_box_to_world(group) -> np.ndarray:
    """4x4 from box space [0, 1]^3 to world: the axis-aligned world box of the group."""
    boxes = [world_box(item) for item in group]
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    m = np.diag([*(hi - lo), 1.0])
    m[:3, 3] = lo
    return m


def params(group, view: np.ndarray, projection: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the uniform block's floats, the proxy's model-view-projection) of a group."""
    box_to_world = union_box_to_world(group)
    mvp = np.asarray(projection) @ np.asarray(view) @ box_to_world
    out = OVERLAP_PARAMS.zeros()

    def member(name: str) -> np.ndarray:
        return OVERLAP_PARAMS.member(out, name)

    member("ndc_to_box")[:] = np.linalg.inv(mvp).T.ravel()  # GLSL matrices are column-major
    member("box_to_world")[:] = box_to_world.T.ravel()
    step = min(settings.step_length(resources.volume) for resources, _, settings in group)
    threshold = min(settings.early_termination for _, _, settings in group)
    member("step")[:] = (step, threshold, 0.0, 0.0)
    for k, (resources, object_to_world, settings) in enumerate(group):
        tex_to_world = np.asarray(object_to_world, dtype=np.float64) @ resources.volume.unit_box_to_world()
        tex_from_box = np.linalg.inv(tex_to_world) @ box_to_world
        member("tex_from_box")[k] = tex_from_box.T.ravel()
        offset, scale = resources.shader_normalisation
        member("norm")[k] = (offset, scale, 1.0 if getattr(resources.tf, "log_scale", False) else 0.0, 0.0)
        planes = settings.clip_planes
        first = MAX_CLIP_PLANES * k
        member("clip")[first : first + len(planes)] = texture_planes(planes, tex_to_world)
        member("clip_count")[k] = len(planes)
    return out, mvp


def draw_group(group, view: np.ndarray, projection: np.ndarray, depth_texture=None) -> None:
    """Draw one group of overlapping volumes into the bound framebuffer (premultiplied RGBA;
    the caller sets the blending)."""
    import gpu

    clip = any(settings.clip_planes for _, _, settings in group)
    holes = tuple(k for k, (resources, _, _) in enumerate(group) if resources.inside_tex is not None)
    shader = shader_for(len(group), depth_texture is not None, clip, holes)
    batch = cube_batch(shader)
    floats, mvp = params(group, view, projection)
    ubo = gpu.types.GPUUniformBuf(gpu.types.Buffer("FLOAT", floats.size, floats))
    shader.bind()
    shader.uniform_float("model_view_projection", gpu_matrix(mvp))
    shader.uniform_block("ov", ubo)
    for k, (resources, _, _) in enumerate(group):
        shader.uniform_sampler(f"volume_tex{k}", resources.volume_tex)
        shader.uniform_sampler(f"tf_lut{k}", resources.lut_tex)
        if k in holes:
            shader.uniform_sampler(f"inside_tex{k}", resources.inside_tex)
    if depth_texture is not None:
        shader.uniform_sampler("depth_tex", depth_texture)
    gpu.state.face_culling_set("FRONT")  # back faces: one fragment a pixel, the camera inside too
    batch.draw(shader)
    gpu.state.face_culling_set("NONE")
