"""Volume-movie playback: steps per second the preview swaps on this machine, with
the decode / upload / draw split, beside VTK playing the same series.

    .venv/bin/python benchmarks/playback_benchmark.py [--sizes 128 256] [--steps 8] [--resolution 512]

A series of float32 volumes (a blob advected across the box) written as OpenVDB
(VolViz) and as uncompressed .vti (VTK). VolViz per step: decode = ``read_vdb``,
upload = ``fit_to_gpu`` + ``VolumeResources.create`` (3D texture, occupancy bricks),
draw = one 512x512 composite frame; "synchronous" is their sum, "decode ahead"
runs the next step's decode in a background thread while this one uploads and
draws, with the empty-space brick ranges the first frame of a new volume needs
(what a prefetching frame handler can reach). Medians over the steps after
a warm-up pass.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from preview_benchmark import open_addon  # noqa: E402


def blob_step(n: int, k: int, steps: int) -> np.ndarray:
    axis = (np.arange(n) + 0.5) / n
    x, y, z = np.meshgrid(axis, axis, axis, indexing="ij")
    cx = 0.25 + 0.5 * k / max(steps - 1, 1)
    return np.exp(-((x - cx) ** 2 + (y - 0.5) ** 2 + (z - 0.5) ** 2) / (2 * 0.12**2)).astype(np.float32)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[128, 256])
    parser.add_argument("--steps", type=int, default=8)
    parser.add_argument("--resolution", type=int, default=512)
    parser.add_argument("--out", type=Path, default=Path("out/bench-playback"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    addon = open_addon()
    from volviz.addon import camera as camera_math
    from volviz.addon import transfer_function as tfm
    from volviz.addon.empty_space import brick_value_ranges
    from volviz.addon.preview_settings import PreviewSettings
    from volviz.addon.volume import Volume, affine_from_voxel_size

    addon.gpu_shaders.gpu_context.init_gpu()
    raymarch = addon.gpu_shaders.raymarch
    fit_to_gpu = addon.gpu_shaders.volume_fit.fit_to_gpu
    read_vdb, write_vdb = addon.operators.vdb_files.read_vdb, addon.operators.vdb_files.write_vdb
    tf = tfm.from_relative((0.0, 1.0), tfm.COOL_TO_WARM, ((0.0, 0.0), (0.1, 0.0), (1.0, 1.0)), 8.0)
    rows = []
    for n in args.sizes:
        affine = affine_from_voxel_size(2.0 / n, (-1.0 + 1.0 / n,) * 3)
        vdbs, vtis = [], []
        import vtk
        from vtk.util import numpy_support

        for k in range(args.steps):
            data = blob_step(n, k, args.steps)
            vdbs.append(write_vdb(args.out / f"blob{n}_{k + 1:04d}.vdb", [Volume(data, affine, field_name="density")]))
            image = vtk.vtkImageData()
            image.SetDimensions(n, n, n)
            image.SetSpacing(*(2.0 / n,) * 3)
            image.SetOrigin(*(-1.0 + 1.0 / n,) * 3)
            image.GetPointData().SetScalars(numpy_support.numpy_to_vtk(np.ravel(data, order="F"), deep=True))
            writer = vtk.vtkXMLImageDataWriter()
            writer.SetFileName(str(args.out / f"blob{n}_{k + 1:04d}.vti"))
            writer.SetInputData(image)
            writer.SetDataModeToBinary()
            writer.SetCompressorTypeToNone()
            writer.Write()
            vtis.append(str(args.out / f"blob{n}_{k + 1:04d}.vti"))
        first = read_vdb(vdbs[0])[0]
        cam = camera_math.frame_points(first.world_corners(), args.resolution, args.resolution, fov_x=math.radians(40))
        settings = PreviewSettings()

        def upload_and_draw(volume, cam=cam, settings=settings, ranges=None):
            t = time.perf_counter()
            fitted, _level = fit_to_gpu(volume)
            resources = raymarch.VolumeResources.create(fitted, tf)
            if ranges is not None and fitted is volume:
                resources.brick_ranges = ranges  # computed ahead, off the main thread
            t1 = time.perf_counter()
            raymarch.render_offscreen(resources, cam, settings)
            return t1 - t, time.perf_counter() - t1

        decode, upload, draw = [], [], []
        for path in vdbs * 2:  # warm-up pass, then the timed one
            t = time.perf_counter()
            volume = read_vdb(path)[0]
            d = time.perf_counter() - t
            u, w = upload_and_draw(volume)
            decode.append(d), upload.append(u), draw.append(w)
        decode, upload, draw = (np.median(x[args.steps :]) for x in (decode, upload, draw))

        # Decode ahead: the next step's read and its empty-space brick ranges run in a thread
        # while this one uploads and draws.
        def decode_ahead(path):
            volume = read_vdb(path)[0]
            return volume, brick_value_ranges(volume.data)

        with ThreadPoolExecutor(1) as pool:
            future = pool.submit(decode_ahead, vdbs[0])
            t = time.perf_counter()
            for k in range(args.steps):
                volume, ranges = future.result()
                future = pool.submit(decode_ahead, vdbs[(k + 1) % args.steps])
                upload_and_draw(volume, ranges=ranges)
            ahead = (time.perf_counter() - t) / args.steps
            future.result()
        spec = {
            "files": vtis,
            "sample_distance": 1.0 / n,  # voxel / 2, as the VolViz default of 2 samples per voxel
            "width": args.resolution,
            "height": args.resolution,
            "eye": list(cam.camera_to_world[:3, 3]),
            "target": list(cam.camera_to_world[:3, 3] - cam.camera_to_world[:3, 2]),
            "up": list(cam.camera_to_world[:3, 1]),
            "fov_y_degrees": 40.0,  # square image: vertical = horizontal
            "clip": [0.1, 50.0],
            "tf_values": np.linspace(0, 1, 64).tolist(),
            "tf_colors": tf.color_at(np.linspace(0, 1, 64)).tolist(),
            "tf_sigma": tf.extinction_at(np.linspace(0, 1, 64)).tolist(),
            "opacity_unit_distance": 2.0 / n,
        }
        spec_path = args.out / f"vtk_spec_{n}.json"
        spec_path.write_text(json.dumps(spec))
        done = subprocess.run([sys.executable, str(HERE / "vtk_playback_peer.py"), str(spec_path)],
                              capture_output=True, text=True, check=True)  # fmt: skip
        peer = json.loads(done.stdout.strip().splitlines()[-1])
        rows.append({"size": n, "decode": decode, "upload": upload, "draw": draw,
                     "sync_steps_per_s": 1.0 / (decode + upload + draw), "ahead_steps_per_s": 1.0 / ahead,
                     "vtk_decode": peer["decode"], "vtk_draw": peer["draw"],
                     "vtk_steps_per_s": 1.0 / (peer["decode"] + peer["draw"]), "vtk": peer["version"]})  # fmt: skip
        print(json.dumps(rows[-1]), flush=True)
    lines = [
        "| volume | VolViz decode s | upload s | draw s | VolViz steps/s (synchronous) | VolViz steps/s (decode ahead) "
        "| VTK decode s | VTK draw s | VTK steps/s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ours = (
            f"| {r['size']}^3 | {r['decode']:.3f} | {r['upload']:.3f} | {r['draw']:.3f} | {r['sync_steps_per_s']:.1f} "
        )
        peer = (
            f"| {r['ahead_steps_per_s']:.1f} | {r['vtk_decode']:.3f} | {r['vtk_draw']:.3f} "
            f"| {r['vtk_steps_per_s']:.1f} |"
        )
        lines.append(ours + peer)
    table = "\n".join(lines)
    print(table)
    (args.out / "playback_benchmark.md").write_text(table + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
