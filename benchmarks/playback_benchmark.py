"""Volume-movie playback: steps per second the preview swaps on this machine, with
the decode / upload / draw split, beside VTK playing the same series.

    .venv/bin/python benchmarks/playback_benchmark.py [--sizes 128 256] [--steps 12] [--resolution 512]
        [--no-hugepages] [--smoke]

It runs itself with ``GLIBC_TUNABLES=glibc.malloc.hugetlb=1`` (as the ``volviz`` command
does) unless ``--no-hugepages``: Mesa allocates each new 3D texture with malloc, and with
transparent huge pages on "madvise" (this machine, Debian's default) a 64 MB texture is
16,384 page faults of 4 KiB, 0.06 s of its 0.065 s upload; with the tunable, 32 faults and
0.02 s. The playback cache's rows read each step back from ``.volviz-playback`` (raw
float32) instead of decoding its VDB. Where VTK is not installed its columns read nan.

A series of float32 volumes (a blob advected across the box) written as OpenVDB
(VolViz) and as uncompressed .vti (VTK). VolViz per step: decode = ``read_vdb``,
``fit_to_gpu`` and the empty-space brick ranges (what the background thread does),
upload = ``VolumeResources.create`` (3D texture), draw = one 512x512 composite frame;
"synchronous" is their sum (medians over the steps after a warm-up pass).

"Played" runs the add-on's own path on a Volume sequence object: ``frame_set`` (the
frame handler decodes the next steps in its thread), the viewport's draw items (the
step swapped in: uploaded ahead, or uploaded now), one offscreen frame, then what the
upload-ahead timer does between frames. It is played looping, three times round (the
first fills the decode-ahead pipeline; the two after it are counted): as fast as it
goes (steps/s), then on a clock as Blender plays with frame dropping, at that rate or
the highest of 90 %, 80 %, ... of it that drops no frame. Each frame's image says which
step it showed (the blob's centroid against each step's): wrong, shown twice, skipped.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import harness
import numpy as np

HERE = harness.HERE
# More steps than the decode-ahead keeps (step_prefetch.MIN_KEEP, 8): a long movie decodes each.
SMOKE = {"sizes": [16], "steps": 10, "resolution": 32}


def blob_step(n: int, k: int, steps: int) -> np.ndarray:
    axis = (np.arange(n) + 0.5) / n
    x, y, z = np.meshgrid(axis, axis, axis, indexing="ij")
    cx = 0.25 + 0.5 * k / max(steps - 1, 1)
    return np.exp(-((x - cx) ** 2 + (y - 0.5) ** 2 + (z - 0.5) ** 2) / (2 * 0.12**2)).astype(np.float32)


def _centroid_x(image: np.ndarray) -> float:
    weight = image[..., 3].astype(np.float64)
    return float((weight * np.arange(image.shape[1])).sum() / max(weight.sum(), 1e-30))


def play_sequence(
    addon, vdbs, cam, tf, long_movie: bool, interactive: bool = False, passes: int = 3, cache: bool = False
) -> dict:
    """Play the files as a Volume sequence through the add-on's frame handler, prefetcher,
    upload-ahead and draw items (see the module docstring). ``long_movie``: as a movie
    longer than the memory budgets, only the fewest steps kept decoded (MIN_KEEP) and on
    the GPU (MIN_STEPS_ON_GPU), so every step is decoded and uploaded again each time
    round; else the add-on's own budgets, which hold these steps. ``interactive``: drawn at
    the object's 'While Moving' step, as the viewport draws while the animation plays.
    ``cache``: steps read back from the playback cache (written by the first pass), else
    decoded from their VDBs every time."""
    bridge = addon.addon.bridge
    prefetch, gpu_cache = bridge.step_prefetch, bridge.preview_cache
    saved = prefetch.MEMORY_BUDGET, gpu_cache.STEP_TEXTURE_BUDGET, prefetch.USE_PLAYBACK_CACHE
    if long_movie:
        prefetch.MEMORY_BUDGET, gpu_cache.STEP_TEXTURE_BUDGET = 1, 0
    prefetch.USE_PLAYBACK_CACHE = cache
    try:
        return _play(addon, prefetch, gpu_cache, vdbs, cam, tf, interactive, passes)
    finally:
        prefetch.MEMORY_BUDGET, gpu_cache.STEP_TEXTURE_BUDGET, prefetch.USE_PLAYBACK_CACHE = saved


def _play(addon, prefetch, cache, vdbs, cam, tf, interactive: bool, passes: int) -> dict:
    import bpy

    ui = addon.addon.ui
    raymarch = addon.gpu_shaders.raymarch
    scene = addon.addon.bridge.scene_setup.reset_to_empty_scene()
    result = addon.addon.bridge.import_series.BakeResult(files=[Path(p) for p in vdbs], times=list(range(len(vdbs))))
    obj = addon.addon.bridge.import_series.make_volume_sequence(scene.collection, result, frame_start=1)
    addon.addon.bridge.tf_settings.apply_transfer_function(obj.volviz, tf)  # the synchronous run's TF
    prefetch.PREFETCH_WITHOUT_WINDOW = True
    prefetch.PREFETCHER.clear()
    cache.clear()
    frames = list(range(1, len(vdbs) + 1))
    scene.frame_start, scene.frame_end = frames[0], frames[-1]  # playback loops over the steps

    def draw_frame(frame):
        scene.frame_set(frame)  # the frame handler: decode ahead
        return raymarch.render_items(ui.viewport_draw.draw_items([obj], interactive=interactive), cam)

    # Each step's own image (everything waited for), to tell which step a frame showed.
    reference = []
    for frame in frames:
        reference.append(_centroid_x(draw_frame(frame)))
        prefetch.PREFETCHER.wait_all()
    reference = np.asarray(reference)

    def run(rate=None):
        """Play the sequence ``passes`` times round, looping; the first pass fills the
        decode-ahead pipeline (as fast as it goes), the others are counted. With a rate,
        frames follow a clock as Blender's playback with frame dropping does: frame k is
        due at k / rate; one that is drawn late delays the next, and once a whole frame
        late, the clock's frame is drawn and those between are dropped (skipped)."""
        scene.frame_set(frames[0] - 1)
        cache.clear()
        prefetch.PREFETCHER.clear()
        for frame in frames:  # fill the pipeline
            draw_frame(frame)
            cache.upload_ahead(obj)
        stats, start = dataclasses.replace(prefetch.STATS), time.perf_counter()
        sequence = frames * (passes - 1)
        shown, drawn, k = [], [], 0
        while k < len(sequence):
            if rate:
                while time.perf_counter() < start + k / rate:  # idle until due: the timer's polls
                    cache.upload_ahead(obj)
                    time.sleep(cache.UPLOAD_AHEAD_POLL_S)
            image = draw_frame(sequence[k])
            shown.append(int(np.argmin(np.abs(reference - _centroid_x(image)))) + 1)
            drawn.append(sequence[k])
            cache.upload_ahead(obj)  # between frames
            k = max(k + 1, int((time.perf_counter() - start) * rate)) if rate else k + 1
        seconds = time.perf_counter() - start
        now = prefetch.STATS
        steps = np.diff(shown)
        return {
            "steps_per_s": len(drawn) / seconds,
            "wrong": int(sum(a != b for a, b in zip(shown, drawn, strict=True))),
            "shown_twice": int(np.sum(steps == 0)),
            "skipped": len(sequence) - len(drawn),
            "stalls": now.stalls - stats.stalls,
            "uploaded_ahead": now.uploaded_ahead - stats.uploaded_ahead,
            "frames": now.frames - stats.frames,
        }

    fast = run()
    # The highest of these fractions of that rate played without a skipped frame.
    for fraction in (1.0, 0.9, 0.8, 0.7, 0.6, 0.5):
        paced = run(rate=fraction * fast["steps_per_s"])
        if paced["skipped"] == 0:
            break
    prefetch.PREFETCHER.clear()
    cache.clear()
    bpy.data.objects.remove(obj)
    played = {f"played_{k}": v for k, v in fast.items()}
    return {
        **played,
        **{f"paced_{k}": v for k, v in paced.items()},
        "paced_steps_per_s": fraction * fast["steps_per_s"],
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[128, 256])
    parser.add_argument("--steps", type=int, default=12)  # more than MIN_KEEP: a long movie decodes each
    parser.add_argument("--resolution", type=int, default=512)
    parser.add_argument("--out", type=Path, default=Path("out/bench-playback"))
    parser.add_argument("--no-hugepages", action="store_true", help="malloc's 4 KiB pages (no tunable)")
    args = harness.parse_args(parser, SMOKE, argv)
    if not args.no_hugepages and "glibc.malloc.hugetlb" not in os.environ.get("GLIBC_TUNABLES", ""):
        tunables = ":".join(t for t in (os.environ.get("GLIBC_TUNABLES"), "glibc.malloc.hugetlb=1") if t)
        os.execve(sys.executable, [sys.executable, *sys.argv], {**os.environ, "GLIBC_TUNABLES": tunables})
    args.out.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(args.out / ".volviz-playback", ignore_errors=True)  # the cache rows write their own
    addon = harness.open_addon()
    with_vtk = harness.peer_installed("vtk")
    from volviz.core import camera as camera_math
    from volviz.core import transfer_function as tfm
    from volviz.core.empty_space import brick_value_ranges
    from volviz.core.preview_settings import PreviewSettings
    from volviz.core.volume import Volume, affine_from_voxel_size

    addon.gpu_shaders.gpu_context.init_gpu()
    raymarch = addon.gpu_shaders.raymarch
    fit_to_gpu = addon.gpu_shaders.volume_fit.fit_to_gpu
    read_vdb, write_vdb = addon.addon.bridge.vdb_read.read_vdb, addon.addon.bridge.vdb_write.write_vdb
    playback_cache = addon.core.playback_cache
    tf = tfm.from_relative((0.0, 1.0), tfm.COOL_TO_WARM, ((0.0, 0.0), (0.1, 0.0), (1.0, 1.0)), 8.0)
    rows = []
    for n in args.sizes:
        affine = affine_from_voxel_size(2.0 / n, (-1.0 + 1.0 / n,) * 3)
        vdbs, vtis = [], []
        for k in range(args.steps):
            data = blob_step(n, k, args.steps)
            vdbs.append(write_vdb(args.out / f"blob{n}_{k + 1:04d}.vdb", [Volume(data, affine, field_name="density")]))
            if not with_vtk:
                continue
            vtk = harness.import_vtk()
            from vtk.util import numpy_support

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

        decode, cached, upload, draw = [], [], [], []
        limit = addon.gpu_shaders.volume_fit.texture_limit()
        for path in vdbs * 2:  # warm-up pass, then the timed one
            t = time.perf_counter()
            fitted, level = fit_to_gpu(read_vdb(path)[0])
            ranges = brick_value_ranges(fitted.data)
            decoded = time.perf_counter() - t
            playback_cache.write(path, None, limit, playback_cache.CachedStep(fitted, level, ranges))
            t_read = time.perf_counter()
            playback_cache.read(path, None, limit)
            cached.append(time.perf_counter() - t_read)
            t1 = time.perf_counter()
            resources = raymarch.VolumeResources.create(fitted, tf)
            resources.brick_ranges = ranges
            t2 = time.perf_counter()
            raymarch.render_offscreen(resources, cam, settings)
            decode.append(decoded), upload.append(t2 - t1), draw.append(time.perf_counter() - t2)
        decode, cached, upload, draw = (np.median(x[args.steps :]) for x in (decode, cached, upload, draw))
        cases = {  # the fine step (2 samples per voxel, VTK's sample distance), then the viewport's while playing
            "fits in memory, 2 spv": play_sequence(addon, vdbs, cam, tf, False),
            "long movie: every step decoded and uploaded, 2 spv": play_sequence(addon, vdbs, cam, tf, True),
            "fits in memory, 0.5 spv (while playing)": play_sequence(addon, vdbs, cam, tf, False, interactive=True),
            "long movie: every step decoded and uploaded, 0.5 spv (while playing)": play_sequence(
                addon, vdbs, cam, tf, True, interactive=True
            ),
            "long movie from the playback cache, 2 spv": play_sequence(addon, vdbs, cam, tf, True, cache=True),
            "long movie from the playback cache, 0.5 spv (while playing)": play_sequence(
                addon, vdbs, cam, tf, True, interactive=True, cache=True
            ),
        }
        print(json.dumps({"size": n, **cases}), flush=True)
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
        peer = {"decode": math.nan, "draw": math.nan, "version": None}  # where VTK is not installed
        if with_vtk:
            done = subprocess.run(
                [sys.executable, str(HERE / "vtk_playback_peer.py"), str(spec_path)],
                capture_output=True,
                text=True,
                check=True,
            )
            peer = json.loads(done.stdout.strip().splitlines()[-1])
        rows.append(
            {
                "size": n,
                "decode": decode,
                "cache_read": cached,
                "upload": upload,
                "draw": draw,
                "sync_steps_per_s": 1.0 / (decode + upload + draw),
                "cases": cases,
                "vtk_decode": peer["decode"],
                "vtk_draw": peer["draw"],
                "vtk_steps_per_s": 1.0 / (peer["decode"] + peer["draw"]),
                "vtk": peer["version"],
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    columns = ["volume", "VolViz decode s", "cache read s", "upload s", "draw s", "VolViz steps/s (synchronous)"]
    columns += ["from the cache", "VTK decode s", "VTK draw s", "VTK steps/s"]
    cells = [
        [f"{r['size']}^3", f"{r['decode']:.3f}", f"{r['cache_read']:.3f}", f"{r['upload']:.3f}", f"{r['draw']:.3f}"]
        + [f"{r['sync_steps_per_s']:.1f}", f"{1.0 / (r['cache_read'] + r['upload'] + r['draw']):.1f}"]
        + [f"{r['vtk_decode']:.3f}", f"{r['vtk_draw']:.3f}", f"{r['vtk_steps_per_s']:.1f}"]
        for r in rows
    ]
    lines = [harness.markdown_table(columns, cells), ""]
    columns = ["volume", "played", "VolViz steps/s", "vs VTK", "stalls / uploaded ahead", "wrong / shown twice"]
    columns += ["sustained steps/s (no frame skipped)", "skipped there"]
    cells = []
    for r in rows:
        for case, c in r["cases"].items():
            cells.append(
                [f"{r['size']}^3", case, f"{c['played_steps_per_s']:.1f}"]
                + [f"{c['played_steps_per_s'] / r['vtk_steps_per_s']:.1f}x"]
                + [f"{c['played_stalls']} / {c['played_uploaded_ahead']} of {c['played_frames']}"]
                + [f"{c['played_wrong'] + c['paced_wrong']} / {c['played_shown_twice'] + c['paced_shown_twice']}"]
                + [f"{c['paced_steps_per_s']:.1f}", f"{c['paced_skipped']} of {c['paced_frames'] + c['paced_skipped']}"]
            )
    lines.append(harness.markdown_table(columns, cells))
    table = "\n".join(lines)
    hugepages = "glibc.malloc.hugetlb=1" in os.environ.get("GLIBC_TUNABLES", "")
    table += f"\n\nGLIBC_TUNABLES: {os.environ.get('GLIBC_TUNABLES', '(unset)')} (huge pages for malloc: {hugepages})"
    print(table)
    (args.out / "playback_benchmark.md").write_text(table + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
