"""Sparse VDB clouds: the brick atlas beside the dense texture on a cloud both hold, and a
cloud in a 2048^3 extent that only the atlas holds; VTK's GPU ray cast of the dense cloud
beside them (same volume, camera, TF table, sample distance).

    .venv/bin/python benchmarks/sparse_benchmark.py [--size 512] [--big 2048] [--big-fill 0.01]
        [--budget-mb MB] [--resolution 512] [--repeats 3] [--out DIR] [--smoke]

Each cloud is blobs of 64^3 voxels at random places (seeded). Prints a markdown table (and
writes it with a JSON copy to --out): the time to read the VDB (dense over the active box,
or the stored bricks one layer at a time), the bytes on the GPU, the frame rate at
--resolution^2 (minimum of the repeats after one untimed frame), and the sparse image's
largest difference from the dense one.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import harness
import numpy as np
from harness import timed
from preview_benchmark import run_vtk_peer

ROOT = harness.ROOT
PIECE = 64
# The big cloud at 256^3 fits a dense texture: read under a 16 MiB budget, it takes the atlas.
SMOKE = {"size": 128, "big": 256, "budget_mb": 16, "resolution": 32, "repeats": 1}


def _piece() -> np.ndarray:
    """One blob: (1 - r^2)^2 inside a sphere touching the piece's faces, 0 outside."""
    c = (PIECE - 1) / 2
    i, j, k = np.meshgrid(*(np.arange(PIECE),) * 3, indexing="ij")
    q = ((i - c) ** 2 + (j - c) ** 2 + (k - c) ** 2) / (PIECE / 2 - 1) ** 2
    return np.where(q < 1, (1 - q) ** 2, 0).astype(np.float32)


def write_cloud(addon, path: Path, edge: int, fill: float, seed: int) -> int:
    """A VDB of blobs placed at random in an edge^3 box (one in each corner, so the active
    box is the whole extent), about ``fill`` of the box's bricks holding them; the pieces."""
    vdb = addon.addon.bridge.vdb_format.openvdb_module()
    grid = vdb.FloatGrid()
    grid.name = "density"
    rng = np.random.default_rng(seed)
    count = max(2, round(fill * edge**3 / PIECE**3))
    corners = [(0, 0, 0), (edge - PIECE,) * 3]
    offsets = corners + [tuple(int(v) for v in rng.integers(0, edge - PIECE, 3)) for _ in range(count - 2)]
    piece = _piece()
    for offset in offsets:
        grid.copyFromArray(piece, ijk=offset)  # overlapping pieces: the later one's voxels
    grid.transform = vdb.createLinearTransform(np.diag([2.0 / edge] * 3 + [1.0]).tolist())
    vdb.write(str(path), grids=[grid])
    return len(offsets)


def _draw_rates(raymarch, resources, cam, cases, repeats):
    rates, images = {}, {}
    for name, settings in cases.items():
        wall, _cpu, image = timed(lambda s=settings: raymarch.render_offscreen(resources, cam, s), repeats)
        rates[name], images[name] = 1.0 / wall, image
    return rates, images


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=512, help="edge of the cloud both paths hold")
    parser.add_argument("--fill", type=float, default=0.03, help="its share of blob voxels")
    parser.add_argument("--big", type=int, default=2048, help="edge of the cloud only the atlas holds")
    parser.add_argument("--big-fill", type=float, default=0.01)
    parser.add_argument(
        "--budget-mb", type=float, default=None, help="the GPU budget the big cloud is read under (the preview's)"
    )
    parser.add_argument("--resolution", type=int, default=512)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default=str(ROOT / "out" / "bench-sparse"))
    args = harness.parse_args(parser, SMOKE, argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    os.environ["VOLVIZ_CACHE_DIR"] = str(out / "cache")  # the brick cache's entries stay with the run's files
    budget = None if args.budget_mb is None else int(args.budget_mb * 2**20)
    addon = harness.open_addon()
    from volviz.core import camera
    from volviz.core import transfer_function as tfm
    from volviz.core.preview_settings import PreviewSettings

    gpu_info = addon.gpu_shaders.gpu_context.init_gpu()
    raymarch, progress = addon.gpu_shaders.raymarch, addon.core.progress
    vdb_read = addon.addon.bridge.vdb_read
    vdb_format = addon.addon.bridge.vdb_format
    tf = tfm.from_relative((0.0, 1.0), tfm.COOL_TO_WARM, ((0.0, 0.0), (0.1, 0.0), (1.0, 1.0)), 8.0)
    cases = {
        "composite": PreviewSettings(),
        "mip": PreviewSettings(mode="mip"),
        "iso": PreviewSettings(mode="iso", iso_value=0.5),
    }
    rows, report = [], {"gpu": gpu_info.renderer, "cores": os.cpu_count()}

    # 1. A cloud both paths hold.
    path = out / "cloud.vdb"
    pieces = write_cloud(addon, path, args.size, args.fill, seed=1)
    t = time.perf_counter()
    dense = vdb_read.read_vdb(path)[0]
    dense_read = time.perf_counter() - t
    t = time.perf_counter()
    grid = vdb_format.openvdb_module().read(str(path), "density")  # what the preview's read takes, by name
    sparse = progress.run_steps(
        vdb_read.scan_vdb_bricks(path, grid, addon.gpu_shaders.volume_fit.PREVIEW_MEMORY_BUDGET)
    )
    sparse_read = time.perf_counter() - t
    fov = math.radians(40.0)
    cam = camera.frame_points(dense.world_corners(), args.resolution, args.resolution, fov_x=fov)
    t = time.perf_counter()
    dense_res = raymarch.VolumeResources.create(dense, tf)
    dense_upload = time.perf_counter() - t
    t = time.perf_counter()
    sparse_res = raymarch.VolumeResources.create_sparse(sparse, tf)
    sparse_upload = time.perf_counter() - t
    dense_rates, dense_images = _draw_rates(raymarch, dense_res, cam, cases, args.repeats)
    sparse_rates, sparse_images = _draw_rates(raymarch, sparse_res, cam, cases, args.repeats)
    difference = {m: float(np.abs(sparse_images[m] - dense_images[m]).max()) for m in cases}
    vtk = run_vtk_peer(dense, tf, cam, fov, args.repeats, out, "vtk", [["gpu", "composite"], ["gpu", "mip"]])
    vtk_rates = {key.split(":")[1]: 1.0 / r["seconds"] for key, r in vtk.items() if "seconds" in r}
    label = f"{args.size}^3, {pieces} blobs ({100 * sparse.fill:.1f}% of bricks stored)"
    rows.append(("VolViz dense texture", label, dense_read, dense_upload, dense.data.nbytes, dense_rates, {}))
    rows.append(
        ("VolViz brick atlas", label, sparse_read, sparse_upload, sparse_res.volume_tex_bytes, sparse_rates, difference)
    )
    if vtk:
        vtk_row = ("VTK vtkGPUVolumeRayCastMapper (dense)", label, math.nan, math.nan, dense.data.nbytes, vtk_rates, {})
        rows.append(vtk_row)
    del dense_res, dense, dense_images

    # 2. A cloud in a box too large for a dense texture (or memory): only the atlas holds it.
    path = out / "big_cloud.vdb"
    t = time.perf_counter()
    pieces = write_cloud(addon, path, args.big, args.big_fill, seed=2)
    report["big_write_s"] = time.perf_counter() - t
    try:
        vdb_read.read_vdb(path)
        report["big_dense"] = "read (this machine holds its box)"
    except addon.core.errors.VolVizError as err:
        report["big_dense"] = str(err)
    t = time.perf_counter()
    big = vdb_read.read_vdb_preview(path, budget_bytes=budget)
    big_read = time.perf_counter() - t
    t = time.perf_counter()
    big_res = raymarch.VolumeResources.create_sparse(big, tf)
    big_upload = time.perf_counter() - t
    big_cam = camera.frame_points(big.world_corners(), args.resolution, args.resolution, fov_x=fov)
    big_rates, _ = _draw_rates(raymarch, big_res, big_cam, cases, args.repeats)
    label = f"{args.big}^3, {pieces} blobs ({100 * big.fill:.1f}% of bricks stored)"
    rows.append(("VolViz brick atlas", label, big_read, big_upload, big_res.volume_tex_bytes, big_rates, {}))
    del big_res
    # 3. The same cloud opened again: its bricks from the brick cache (written by the read above).
    t = time.perf_counter()
    again = vdb_read.read_vdb_preview(path, budget_bytes=budget)
    again_read = time.perf_counter() - t
    t = time.perf_counter()
    again_res = raymarch.VolumeResources.create_sparse(again, tf)
    again_upload = time.perf_counter() - t
    report["cached_bricks_equal"] = bool(
        np.array_equal(again.bricks, big.bricks) and np.array_equal(again.coords, big.coords)
    )
    rows.append(
        (
            "VolViz brick atlas, opened again (brick cache)",
            label,
            again_read,
            again_upload,
            again_res.volume_tex_bytes,
            {},
            {},
        )
    )
    del again_res, again
    rows.append(("VolViz dense texture", label, math.nan, math.nan, 4 * args.big**3, {}, {}))

    columns = ["path", "cloud", "read s", "upload s", "GPU MiB", "composite fps", "MIP fps", "iso fps"]
    columns.append("max difference")
    cells = []
    for name, cloud, read, upload, nbytes, rates, diff in rows:
        fps = [f"{rates[m]:.2f}" if m in rates else "-" for m in cases]
        worst = f"{max(diff.values()):.1e}" if diff else "-"
        cells.append([name, cloud, f"{read:.2f}", f"{upload:.2f}", f"{nbytes / 2**20:,.0f}", *fps, worst])
    lines = [
        f"Sparse clouds: {gpu_info.renderer}, {os.cpu_count()} cores, {args.resolution}x{args.resolution}, "
        f"fps the best of {args.repeats} after one untimed frame; difference: the atlas's image against the "
        "dense texture's (premultiplied RGBA).",
        "",
        harness.markdown_table(columns, cells),
    ]
    lines += ["", f"The big cloud's dense read: {report['big_dense']}"]
    lines += [
        "",
        "The big cloud's first read scans OpenVDB's tree and writes the brick cache; opened again, its "
        f"bricks come from the cache (the page cache warm), the same bricks: {report['cached_bricks_equal']}",
    ]
    if vtk:
        ratios = {m: sparse_rates[m] / vtk_rates[m] for m in vtk_rates}
        lines += [
            "",
            "Atlas fps / VTK fps on the shared cloud: " + ", ".join(f"{m} {r:.2f}x" for m, r in ratios.items()),
        ]
    text = "\n".join(lines)
    print(text)
    (out / "sparse_benchmark.md").write_text(text + "\n")
    report["rows"] = [
        {
            "path": r[0],
            "cloud": r[1],
            "read_s": r[2],
            "upload_s": r[3],
            "gpu_bytes": r[4],
            "fps": r[5],
            "difference": r[6],
        }
        for r in rows
    ]
    (out / "sparse_benchmark.json").write_text(json.dumps(report, indent=1, default=float))


if __name__ == "__main__":
    main()
