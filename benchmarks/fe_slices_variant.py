"""The render-target formulation of the FE scan conversion, kept for the measurement
the issue asks for (slices as render targets against the compute shader; VolViz uses
the compute pass, the faster here: see benchmarks/fe_benchmark.py).

Each grid slice k is a render target (float colour + 32-bit float depth). Every cell
whose z range holds the slice's voxel centres draws one quad over its xy bounding box,
instanced (one instance per (cell, slice) pair, pairs sorted by slice). The vertex
stage sets the cell up (corners, the map's coefficients, hull slabs: the compute
pass's own code, gpu_shaders/fe_cell_lib.glsl); the fragment stage runs the same
inverse map and writes the cell's interpolation with gl_FragDepth = cell id / 2^24,
so the depth test (LESS) keeps the lowest cell, the compute pass's rule, in one pass
and without atomics. Hit counts (for cells holding no voxel centre) come from an
image atomic per inside fragment. Hexahedra and up to three fields: what the
benchmark needs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

TEX_WIDTH = 1024
HERE = Path(__file__).resolve().parent


def slices_shader(addon):
    """The variant's shader, compiled on first use and cached as the compute pass's are
    (``shader_library.compiled``)."""
    return addon.gpu_shaders.shader_library.compiled("fe_slices_variant", (), lambda: _slices_info(addon))


def _slices_info(addon):
    import gpu

    sc = addon.gpu_shaders.scan_convert
    source = addon.gpu_shaders.shader_library.source
    iface = gpu.types.GPUStageInterfaceInfo("volviz_fe_slices_iface")
    for name in ("a0", "a1", "a2", "a3", "a4", "a5", "a6", "a7", "n0", "n1", "n2", "n3", "n4", "n5"):
        iface.flat("VEC3", name)
    for name in ("range01", "range23", "range45", "base_size"):
        iface.flat("VEC4", name)
    iface.flat("VEC2", "cell_depth")
    iface.flat("IVEC4", "nodes_a")
    iface.flat("IVEC4", "nodes_b")
    info = gpu.types.GPUShaderCreateInfo()
    info.vertex_in(0, "VEC2", "quad")
    info.vertex_out(iface)
    info.sampler(0, "FLOAT_2D", "point_tex")
    info.sampler(1, "FLOAT_2D", "node_tex")
    info.sampler(2, "FLOAT_2D", "info_tex")
    info.sampler(3, "FLOAT_2D", "point_values_tex")
    info.sampler(4, "FLOAT_2D", "cell_values_tex")
    info.sampler(5, "FLOAT_2D", "pair_tex")
    info.image(0, "R32UI", "UINT_2D", "hit_count", qualifiers={"READ", "WRITE"})
    info.push_constant("INT", "first_pair")
    info.push_constant("INT", "slice")
    info.push_constant("IVEC3", "grid_shape")
    info.fragment_out(0, "VEC4", "frag_color")
    info.depth_write("ANY")
    info.define("CELL_HEXAHEDRON", "1")
    info.define("TEX_WIDTH", str(TEX_WIDTH))
    info.define("POINT_WIDTH", str(sc.POINT_WIDTH))
    info.define("INSIDE_EPS", repr(sc.INSIDE_EPS))
    info.define("NEWTON_ITERATIONS", str(sc.NEWTON_ITERATIONS))
    info.define("NEWTON_TOLERANCE", repr(sc.NEWTON_TOLERANCE))
    info.define("HULL_MARGIN", repr(sc.HULL_MARGIN))
    lib = source("fe_cell_lib.glsl")
    info.vertex_source(lib + (HERE / "fe_slices_vert.glsl").read_text())
    info.fragment_source(lib + (HERE / "fe_slices_frag.glsl").read_text())
    return info


def scan_convert_slices(addon, plan):
    """The same outputs as gpu_shaders.scan_convert.scan_convert_gpu, by slices."""
    import gpu
    from gpu_extras.batch import batch_for_shader

    sc = addon.gpu_shaders.scan_convert
    row_texture = addon.gpu_shaders.shader_library.row_texture
    core = addon.core
    if set(plan.primitives.nodes) != {"hexahedron"} or len(plan.fields) > 3:
        raise ValueError("the slices variant takes hexahedra and up to three fields")
    nodes = plan.primitives.nodes["hexahedron"]
    cells = plan.primitives.cell["hexahedron"]
    if len(cells) >= 1 << 24:
        raise ValueError("the slices variant orders cells by a float depth: fewer than 2^24 cells")
    nx, ny, nz = (int(n) for n in plan.grid.shape)
    n = len(cells)
    point_rows = np.zeros((len(plan.index_points), 4), dtype=np.float32)
    point_rows[:, :3] = plan.index_points
    point_tex = sc.point_texture(point_rows)
    node_tex = row_texture(sc.node_rows(nodes), TEX_WIDTH * 4)
    info_rows = np.zeros((n, 4), dtype=np.float32)
    info_rows[:, 0], info_rows[:, 1] = cells // 65536, cells % 65536
    info_tex = row_texture(info_rows, TEX_WIDTH)
    point_values = np.zeros((len(plan.index_points), 4), dtype=np.float32)
    cell_values = np.zeros((n, 4), dtype=np.float32)
    for column, (_name, kind, data) in enumerate(plan.fields):
        if kind == "point":
            point_values[:, column] = data
        else:
            cell_values[:, column] = data[cells]
    point_values_tex = sc.point_texture(point_values)
    cell_values_tex = row_texture(cell_values, TEX_WIDTH)
    # (cell, slice) pairs: the slices whose voxel centres lie in the cell's z range.
    z = plan.index_points[nodes][:, :, 2]
    z_lo = np.maximum(np.ceil(z.min(axis=1) - 1e-6), 0).astype(np.int64)
    z_hi = np.minimum(np.floor(z.max(axis=1) + 1e-6), nz - 1).astype(np.int64)
    spans = np.maximum(z_hi - z_lo + 1, 0)
    pair_cell = np.repeat(np.arange(n), spans)
    pair_slice = np.repeat(z_lo, spans) + (np.arange(spans.sum()) - np.repeat(np.cumsum(spans) - spans, spans))
    order = np.argsort(pair_slice, kind="stable")
    pair_cell, pair_slice = pair_cell[order], pair_slice[order]
    starts = np.searchsorted(pair_slice, np.arange(nz + 1))
    pair_rows = np.zeros((len(pair_cell), 4), dtype=np.float32)
    pair_rows[:, 0], pair_rows[:, 1] = pair_cell // 65536, pair_cell % 65536
    pair_tex = row_texture(pair_rows, TEX_WIDTH)
    hit_tex = gpu.types.GPUTexture((TEX_WIDTH, max(1, -(-n // TEX_WIDTH))), format="R32UI")
    hit_tex.clear(format="UINT", value=(0,))
    shader = slices_shader(addon)
    quad = batch_for_shader(shader, "TRI_STRIP", {"quad": [(0, 0), (1, 0), (0, 1), (1, 1)]})
    color = gpu.types.GPUTexture((nx, ny), format="RGBA32F")
    depth = gpu.types.GPUTexture((nx, ny), format="DEPTH_COMPONENT32F")
    framebuffer = gpu.types.GPUFrameBuffer(color_slots=color, depth_slot=depth)
    out = np.zeros((4, nx, ny, nz), dtype=np.float32)
    with framebuffer.bind():
        gpu.state.viewport_set(0, 0, nx, ny)
        for k in range(nz):
            framebuffer.clear(color=(0.0, 0.0, 0.0, 0.0), depth=1.0)
            count = int(starts[k + 1] - starts[k])
            if count:
                gpu.state.depth_test_set("LESS")
                gpu.state.depth_mask_set(True)
                shader.bind()
                for name, tex in (
                    ("point_tex", point_tex),
                    ("node_tex", node_tex),
                    ("info_tex", info_tex),
                    ("point_values_tex", point_values_tex),
                    ("cell_values_tex", cell_values_tex),
                    ("pair_tex", pair_tex),
                ):
                    shader.uniform_sampler(name, tex)
                shader.image("hit_count", hit_tex)
                shader.uniform_int("first_pair", int(starts[k]))
                shader.uniform_int("slice", k)
                shader.uniform_int("grid_shape", (nx, ny, nz))
                quad.draw_instanced(shader, instance_start=0, instance_count=count)
                pixels = framebuffer.read_color(0, 0, nx, ny, 4, 0, "FLOAT")
                pixels.dimensions = nx * ny * 4
                out[:, :, :, k] = np.asarray(pixels, dtype=np.float32).reshape(ny, nx, 4).transpose(2, 1, 0)
        gpu.state.depth_test_set("NONE")
        gpu.state.depth_mask_set(False)
    hits = np.zeros(plan.cell_count, dtype=np.int64)
    counts = np.asarray(hit_tex.read(), dtype=np.uint32).reshape(-1)[:n]
    np.add.at(hits, cells, counts.astype(np.int64))
    owned = out[3].reshape(-1) > 0
    outs = [np.ascontiguousarray(out[q]).reshape(-1) for q in range(len(plan.fields))]
    filled, sub_voxel = core.scan_convert.fill_sub_voxel_cells(plan, hits, owned, outs)
    shape = (nx, ny, nz)
    active = (owned | filled).reshape(shape)
    grids = {name: o.reshape(shape) for (name, _, _), o in zip(plan.fields, outs, strict=True)}
    report = core.scan_convert.ScanReport(plan.cell_count, int(active.sum()), sub_voxel, plan.primitives.notes())
    return grids, active, report
