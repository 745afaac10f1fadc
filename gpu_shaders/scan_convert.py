"""The GPU scan conversion of FE meshes: a compute shader per cell kind, one
invocation per cell, an owner pass (imageAtomicMin of the cell index) and a
value pass (the owner writes its interpolation), both over the voxel centres
inside the cell. The mesh points and the point fields go up once, a texel per
point; each cell carries only its node numbers (and its cell fields), so what
is uploaded is about the mesh's size, not 8 corners per cell. Cells go in
chunks of ``CHUNK``; the owner image spans them.
Sub-voxel cells and the result assembly are the CPU reference's
(``core/scan_convert.py``), from the hit counts the owner pass writes.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import VolVizError
from ..core.fe_cells import INSIDE_EPS, NEWTON_ITERATIONS
from ..core.scan_convert import ScanPlan, ScanReport, fill_sub_voxel_cells
from . import dealt_dispatch
from .shader_library import compiled, row_texture, source
from .volume_fit import check_gpu_grid

TEX_WIDTH = 1024
POINT_WIDTH = 4096  # texels per row of the point textures
GROUP = 64
CHUNK = TEX_WIDTH * 1024
FIELDS_PER_PASS = 4
NEWTON_TOLERANCE = 1e-5  # residual / cell diagonal, float32
# The owner pass skips bounding-box voxels outside the slabs of the cell's corner projections
# along its face normals (the cell lies in its corners' convex hull), widened by this fraction
# of the normal's length times the cell size: far above float32 rounding (1e-7) and the
# inside test's slack, so nothing the inverse map would accept is skipped.
HULL_MARGIN = 1e-4
KIND_DEFINES = {"tetra": "CELL_TETRA", "hexahedron": "CELL_HEXAHEDRON", "wedge": "CELL_WEDGE"}


def scan_shader(kind: str, owner_pass: bool, fields: int):
    """The scan-conversion pass for one cell kind: the owner pass or the value pass of 1..4 fields (cached)."""
    return compiled("scan_convert", (kind, owner_pass, fields), lambda: _scan_info(kind, owner_pass, fields))


def _scan_info(kind: str, owner_pass: bool, fields: int):
    import gpu

    info = gpu.types.GPUShaderCreateInfo()
    info.sampler(0, "FLOAT_2D", "point_tex")
    info.sampler(1, "FLOAT_2D", "node_tex")
    info.sampler(2, "FLOAT_2D", "info_tex")
    if not owner_pass:
        info.sampler(3, "FLOAT_2D", "point_values_tex")
        info.sampler(4, "FLOAT_2D", "cell_values_tex")
    info.image(0, "R32UI", "UINT_3D", "owner", qualifiers={"READ", "WRITE"})
    if owner_pass:
        info.image(1, "R32F", "FLOAT_2D", "hit_count", qualifiers={"WRITE"})
        info.define("OWNER_PASS", "1")
    else:
        for q in range(fields):
            info.image(1 + q, "R32F", "FLOAT_3D", f"out{q}", qualifiers={"WRITE"})
    info.push_constant("INT", "cell_count")
    info.push_constant("IVEC3", "grid_shape")
    info.define(KIND_DEFINES[kind], "1")
    info.define("TEX_WIDTH", str(TEX_WIDTH))
    info.define("POINT_WIDTH", str(POINT_WIDTH))
    info.define("NQ", str(max(fields, 1)))
    info.define("INSIDE_EPS", repr(INSIDE_EPS))
    info.define("NEWTON_ITERATIONS", str(NEWTON_ITERATIONS))
    info.define("NEWTON_TOLERANCE", repr(NEWTON_TOLERANCE))
    info.define("HULL_MARGIN", repr(HULL_MARGIN))
    info.local_group_size(GROUP, 1, 1)
    dealt_dispatch.declare(info)  # cells cost as their bounding boxes: dealt out to the driver's threads
    info.compute_source(source("fe_cell_lib.glsl") + source("dealt_lib.glsl") + source("scan_convert_comp.glsl"))
    return info


def node_rows(nodes: np.ndarray) -> np.ndarray:
    """(count * 4, 4) rows: each cell's node numbers (padded to 8) as 16-bit halves, the
    high halves in its first two texels and the low halves in the last two (exact in
    float32, as only float textures can be uploaded)."""
    padded = np.empty((len(nodes), 8), dtype=np.int64)
    padded[:, : nodes.shape[1]] = nodes
    padded[:, nodes.shape[1] :] = nodes[:, :1]
    rows = np.empty((len(nodes), 16), dtype=np.float32)
    rows[:, :8] = padded >> 16
    rows[:, 8:] = padded & 0xFFFF
    return rows.reshape(-1, 4)


def point_texture(rows: np.ndarray):
    """A texel per mesh point, POINT_WIDTH to a row."""
    import gpu

    capacity = POINT_WIDTH * gpu.capabilities.max_texture_size_get()
    if len(rows) > capacity:
        raise VolVizError(
            f"{len(rows)} mesh points are more than this GPU's point texture holds ({capacity}); use the CPU backend",
            element="points",
        )
    return row_texture(rows, POINT_WIDTH)


def scan_convert_gpu(plan: ScanPlan) -> tuple[dict, np.ndarray, ScanReport]:
    """GPU owner and value passes; the same outputs as ``scan_convert_cpu``."""
    import gpu

    grid_shape = tuple(int(n) for n in plan.grid.shape)
    check_gpu_grid(grid_shape)
    if plan.cell_count >= 1 << 32:
        raise ValueError("more than 2^32 cells")
    # Images hold the grid with its axes reversed (texel (s, t, r) = voxel [r, t, s]), so what
    # they read back is the C-ordered [i, j, k] array, with no transposing copy.
    image_shape = grid_shape[::-1]
    owner = gpu.types.GPUTexture(image_shape, format="R32UI")
    owner.clear(format="UINT", value=(0,))  # 0: no owner; else 0xFFFFFFFF - cell id (atomicMax)
    point_rows = np.zeros((len(plan.index_points), 4), dtype=np.float32)
    point_rows[:, :3] = plan.index_points
    point_tex = point_texture(point_rows)
    hits = np.zeros(plan.cell_count, dtype=np.int64)
    chunks = []  # (kind, start, stop, node and info textures) kept for the value pass
    for kind, nodes in plan.primitives.nodes.items():
        cells = plan.primitives.cell[kind]
        for start in range(0, len(nodes), CHUNK):
            stop = min(len(nodes), start + CHUNK)
            n = stop - start
            node_tex = row_texture(node_rows(nodes[start:stop]), TEX_WIDTH * 4)
            ids = cells[start:stop]
            info_rows = np.zeros((n, 4), dtype=np.float32)
            info_rows[:, 0], info_rows[:, 1] = ids // 65536, ids % 65536
            info_tex = row_texture(info_rows, TEX_WIDTH)
            hit_tex = gpu.types.GPUTexture((TEX_WIDTH, max(1, -(-n // TEX_WIDTH))), format="R32F")
            hit_tex.clear(format="FLOAT", value=(0.0,))
            shader = scan_shader(kind, True, 0)
            shader.bind()
            shader.uniform_sampler("point_tex", point_tex)
            shader.uniform_sampler("node_tex", node_tex)
            shader.uniform_sampler("info_tex", info_tex)
            shader.image("owner", owner)
            shader.image("hit_count", hit_tex)
            shader.uniform_int("cell_count", n)
            shader.uniform_int("grid_shape", grid_shape)
            dealt_dispatch.dispatch(shader, TEX_WIDTH // GROUP, -(-n // TEX_WIDTH))
            counts = np.asarray(hit_tex.read(), dtype=np.float32).reshape(-1)[:n]
            np.add.at(hits, ids, counts.astype(np.int64))
            chunks.append((kind, start, stop, node_tex, info_tex))
    outs = []
    for q0 in range(0, len(plan.fields), FIELDS_PER_PASS):
        group = plan.fields[q0 : q0 + FIELDS_PER_PASS]
        images = []
        for _ in group:
            tex = gpu.types.GPUTexture(image_shape, format="R32F")
            tex.clear(format="FLOAT", value=(0.0,))
            images.append(tex)
        # Point fields interpolated from a texel per point; cell fields added per cell (the
        # other texture holds 0 in their channel).
        point_values = np.zeros((len(plan.index_points), 4), dtype=np.float32)
        for column, (_name, field_kind, data) in enumerate(group):
            if field_kind == "point":
                point_values[:, column] = data
        point_values_tex = point_texture(point_values)
        for kind, start, stop, node_tex, info_tex in chunks:
            cells = plan.primitives.cell[kind][start:stop]
            cell_values = np.zeros((len(cells), 4), dtype=np.float32)
            for column, (_name, field_kind, data) in enumerate(group):
                if field_kind != "point":
                    cell_values[:, column] = data[cells]
            cell_values_tex = row_texture(cell_values, TEX_WIDTH)  # held until the dispatch
            shader = scan_shader(kind, False, len(group))
            shader.bind()
            shader.uniform_sampler("point_tex", point_tex)
            shader.uniform_sampler("node_tex", node_tex)
            shader.uniform_sampler("info_tex", info_tex)
            shader.uniform_sampler("point_values_tex", point_values_tex)
            shader.uniform_sampler("cell_values_tex", cell_values_tex)
            shader.image("owner", owner)
            for q, tex in enumerate(images):
                shader.image(f"out{q}", tex)
            shader.uniform_int("cell_count", len(cells))
            shader.uniform_int("grid_shape", grid_shape)
            dealt_dispatch.dispatch(shader, TEX_WIDTH // GROUP, -(-len(cells) // TEX_WIDTH))
        # Flat in C order over [i, j, k] (the CPU reference's order too).
        outs += [np.asarray(tex.read(), dtype=np.float32).reshape(-1) for tex in images]
    owned = np.asarray(owner.read(), dtype=np.uint32).reshape(-1) != 0
    filled, sub_voxel = fill_sub_voxel_cells(plan, hits, owned, outs)

    active = (owned | filled).reshape(grid_shape)
    grids = {name: out.reshape(grid_shape) for (name, _, _), out in zip(plan.fields, outs, strict=True)}
    report = ScanReport(plan.cell_count, int(active.sum()), sub_voxel, plan.primitives.notes())
    return grids, active, report
