"""Preview frame rates on this machine, beside VTK's volume mappers, on the same
volume, view, transfer function and sample distance; image error of each against
a fine-step reference.

    .venv/bin/python benchmarks/preview_benchmark.py [--size 256] [--resolution 512] [--repeats 3] [--out DIR]
        [--smoke]

Prints a markdown table (and writes it with a JSON copy to --out). Speed is the
minimum wall time of the repeats after one untimed frame; CPU seconds are the
process's own (VTK's fixed-point mapper uses all cores).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import harness
import numpy as np

ROOT = harness.ROOT
SMOKE = {"size": 16, "resolution": 32, "repeats": 1}


def errors(image_rgb, reference_rgb) -> tuple[float, float]:
    d = np.asarray(image_rgb, np.float64) - np.asarray(reference_rgb, np.float64)
    return float(np.sqrt(np.mean(d * d))), float(np.abs(d).max())


def vtk_peer_command(volume, tf, cam, fov_y: float, repeats: int, out: Path, name: str, runs, iso: float = 0.5):
    """The command that runs VTK's mappers (``vtk_peer.py``) on the same volume, camera
    (vertical field of view ``fov_y``, radians), TF table (64 entries over the TF's 0..1
    range) and sample distance (voxel / 2); its last stdout line is the JSON of the runs."""
    np.save(out / "volume.npy", volume.data)
    table_u = np.linspace(0.0, 1.0, 64)
    voxel = min(volume.voxel_size)
    spec = {
        "volume": str(out / "volume.npy"),
        "spacing": list(volume.voxel_size),
        "origin": list(volume.index_to_world[:3, 3]),
        "tf_values": table_u.tolist(),  # the TF range is 0..1, so values = normalised positions
        "tf_colors": tf.color_at(table_u).tolist(),
        "tf_sigma": tf.extinction_at(table_u).tolist(),
        "opacity_unit_distance": voxel,
        "sample_distance": voxel / 2.0,
        "iso": iso,
        "width": cam.width,
        "height": cam.height,
        "eye": list(cam.camera_to_world[:3, 3]),
        "target": list(cam.camera_to_world[:3, 3] - cam.camera_to_world[:3, 2]),
        "up": list(cam.camera_to_world[:3, 1]),
        "fov_y_degrees": math.degrees(fov_y),
        "clip": [0.1, 50.0],
        "repeats": repeats,
        "out_prefix": str(out / name),
        "runs": runs,
    }
    (out / f"{name}_spec.json").write_text(json.dumps(spec))
    return [sys.executable, str(ROOT / "benchmarks" / "vtk_peer.py"), str(out / f"{name}_spec.json")]


def run_vtk_peer(volume, tf, cam, fov_y: float, repeats: int, out: Path, name: str, runs, iso: float = 0.5) -> dict:
    """VTK's mappers in a subprocess (``vtk_peer_command``): {"mapper:mode": {"seconds",
    "cpu_seconds", "image"} or {"error"}}; {} where VTK is not installed."""
    if not harness.peer_installed("vtk"):
        return {}
    command = vtk_peer_command(volume, tf, cam, fov_y, repeats, out, name, runs, iso)
    done = subprocess.run(command, capture_output=True, text=True, env=dict(os.environ))
    if done.returncode != 0:
        print("VTK peer failed:", done.stderr[-2000:], file=sys.stderr)
        return {}
    return json.loads(done.stdout.strip().splitlines()[-1])


@dataclass
class BenchmarkScene:
    """The preview benchmarks' common input: their options, output folder, the installed
    add-on and its GPU, three Gaussian blobs at --size^3, a TF clear below 10 % of the range (as
    real data's background usually is) and a camera framing them at --resolution^2."""

    args: argparse.Namespace
    out: Path
    addon: object
    gpu_info: object
    volume: object
    tf: object
    fov: float
    cam: object


def benchmark_scene(description: str, argv=None) -> BenchmarkScene:
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--resolution", type=int, default=512)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default=str(ROOT / "out" / "benchmarks"))
    args = harness.parse_args(parser, SMOKE, argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    addon = harness.open_addon()
    from volviz.core import analytic_fields, camera
    from volviz.core import transfer_function as tfm

    gpu_info = addon.gpu_shaders.gpu_context.init_gpu()
    volume = analytic_fields.gaussian_blobs((args.size,) * 3, size=2.0)
    tf = tfm.from_relative((0.0, 1.0), tfm.COOL_TO_WARM, ((0.0, 0.0), (0.1, 0.0), (1.0, 1.0)), 8.0)
    fov = math.radians(40.0)
    cam = camera.frame_points(volume.world_corners(), args.resolution, args.resolution, fov_x=fov)
    return BenchmarkScene(args, out, addon, gpu_info, volume, tf, fov, cam)


def main() -> None:
    bench = benchmark_scene(__doc__.splitlines()[0])
    args, out, addon, gpu_info = bench.args, bench.out, bench.addon, bench.gpu_info
    volume, tf, fov, cam = bench.volume, bench.tf, bench.fov, bench.cam
    from volviz.core.preview_settings import PreviewSettings

    raymarch = addon.gpu_shaders.raymarch
    iso = 0.5
    resources = raymarch.VolumeResources.create(volume, tf)

    def ours(settings):
        return lambda: raymarch.render_offscreen(resources, cam, settings)

    def fine_settings(mode: str) -> PreviewSettings:
        if mode == "iso_flat":  # VTK's isosurface is unshaded here
            return PreviewSettings(mode="iso", samples_per_voxel=16, iso_value=iso, shading=False)
        return PreviewSettings(mode=mode, samples_per_voxel=16, early_termination=0.0, iso_value=iso)

    fine = {
        m: raymarch.render_offscreen(resources, cam, fine_settings(m)) for m in ("composite", "mip", "iso", "iso_flat")
    }
    rows = []
    cases = [
        ("composite", "2 spv, skipping + early termination", PreviewSettings()),
        ("composite", "2 spv, skipping, no early termination", PreviewSettings(early_termination=0.0)),
        (
            "composite",
            "2 spv, no skipping, no early termination",
            PreviewSettings(empty_skip=False, early_termination=0.0),
        ),
        ("composite", "2 spv + jitter", PreviewSettings(jitter=True)),
        ("composite", "0.5 spv (while moving)", PreviewSettings(samples_per_voxel=0.5)),
        ("mip", "2 spv", PreviewSettings(mode="mip")),
        ("mip", "2 spv, range skipping without the bound", PreviewSettings(mode="mip", projection_bound=False)),
        ("mip", "2 spv, no skipping", PreviewSettings(mode="mip", empty_skip=False)),
        ("mip", "0.5 spv (while moving)", PreviewSettings(mode="mip", samples_per_voxel=0.5)),
        ("minip", "2 spv", PreviewSettings(mode="minip")),
        ("average", "2 spv", PreviewSettings(mode="average")),
        ("iso", "2 spv, shaded, skipping", PreviewSettings(mode="iso", iso_value=iso)),
        ("iso", "2 spv, shaded, no skipping", PreviewSettings(mode="iso", iso_value=iso, empty_skip=False)),
        ("iso_flat", "2 spv, unshaded (as VTK here)", PreviewSettings(mode="iso", iso_value=iso, shading=False)),
        ("dvt", "2 spv", PreviewSettings(mode="dvt", iso_value=iso)),
    ]
    for mode, label, settings in cases:
        wall, cpu, image = harness.timed(ours(settings), args.repeats)
        rmse, worst = errors(image[..., :3], fine[mode][..., :3]) if mode in fine else (float("nan"),) * 2
        rows.append(
            {
                "renderer": "VolViz (gpu module)",
                "mode": mode,
                "setting": label,
                "seconds": wall,
                "fps": 1.0 / wall,
                "cpu_seconds": cpu,
                "rmse": rmse,
                "max_error": worst,
            }
        )

    # VTK in a subprocess on the same data, camera, TF table and sample distance (voxel / 2).
    runs = [["fixed_point", "composite"], ["fixed_point", "mip"], ["gpu", "composite"], ["gpu", "mip"], ["gpu", "iso"]]
    vtk_results = run_vtk_peer(volume, tf, cam, fov, args.repeats, out, "vtk", runs, iso=iso)
    for key, result in vtk_results.items():
        mapper, mode = key.split(":")
        name = {
            "fixed_point": "VTK vtkFixedPointVolumeRayCastMapper (CPU)",
            "gpu": "VTK vtkGPUVolumeRayCastMapper (llvmpipe)",
        }[mapper]
        if "error" in result:
            rows.append(
                {
                    "renderer": name,
                    "mode": mode,
                    "setting": result["error"],
                    "seconds": float("nan"),
                    "fps": float("nan"),
                    "cpu_seconds": float("nan"),
                    "rmse": float("nan"),
                    "max_error": float("nan"),
                }
            )
            continue
        reference = fine["iso_flat" if mode == "iso" else mode]
        rmse, worst = errors(np.load(result["image"]), reference[..., :3])
        rows.append(
            {
                "renderer": name,
                "mode": mode,
                "setting": "sample distance voxel/2",
                "seconds": result["seconds"],
                "fps": 1.0 / result["seconds"],
                "cpu_seconds": result["cpu_seconds"],
                "rmse": rmse,
                "max_error": worst,
            }
        )

    best_vtk = {
        m: max(
            (r["fps"] for r in rows if r["renderer"].startswith("VTK") and r["mode"] == m and np.isfinite(r["fps"])),
            default=float("nan"),
        )
        for m in ("composite", "mip", "iso")
    }
    columns = ["renderer", "mode", "setting", "fps", "CPU s/frame", "RMSE", "max error", "fps / best VTK"]
    cells = []
    for r in rows:
        ratio = (
            r["fps"] / best_vtk[r["mode"]]
            if r["mode"] in best_vtk and np.isfinite(best_vtk[r["mode"]])
            else float("nan")
        )
        cells.append(
            [r["renderer"], r["mode"], r["setting"], f"{r['fps']:.2f}", f"{r['cpu_seconds']:.2f}"]
            + [f"{r['rmse']:.1e}", f"{r['max_error']:.1e}", f"{ratio:.2f}"]
        )
    lines = [
        f"Preview benchmark: {args.size}^3 float volume, {args.resolution}x{args.resolution}, "
        f"{gpu_info.renderer}, {os.cpu_count()} cores; error against VolViz at 16 samples per voxel.",
        "",
        harness.markdown_table(columns, cells),
    ]
    # The goal, per mode: VolViz's fastest setting whose error (RMSE and max) is no
    # larger than that of VTK's fastest mapper, against that mapper's rate.
    lines += ["", "At no larger error than VTK's fastest mapper (RMSE and max against the same reference):", ""]
    for m in ("composite", "mip", "iso"):
        vtk = [r for r in rows if r["renderer"].startswith("VTK") and r["mode"] == m and np.isfinite(r["fps"])]
        if not vtk:
            continue
        best = max(vtk, key=lambda r: r["fps"])
        ours = [
            r
            for r in rows
            if r["renderer"].startswith("VolViz")
            and r["mode"] == ("iso_flat" if m == "iso" else m)
            and r["rmse"] <= best["rmse"]
            and r["max_error"] <= best["max_error"]
        ]
        if ours:
            fastest = max(ours, key=lambda r: r["fps"])
            lines.append(
                f"- {m}: VolViz {fastest['setting']} {fastest['fps']:.2f} fps against {best['renderer']} "
                f"{best['fps']:.2f} fps = {fastest['fps'] / best['fps']:.2f}x"
            )
    # What accuracy costs: composite error against the fine render as the step shrinks.
    columns = ["samples per voxel", "opacity corrected", "order", "not corrected", "pre-integrated", "order"]
    lines += ["", "Composite error (RMSE) against 16 samples per voxel, and the order between rows:", ""]
    lines.append(harness.table_header(columns))
    previous = None
    for spv in (0.25, 0.5, 1.0, 2.0, 4.0):
        row = []
        for kwargs in ({}, {"opacity_correction": False}, {"pre_integration": True}):
            image = raymarch.render_offscreen(
                resources, cam, PreviewSettings(samples_per_voxel=spv, early_termination=0.0, **kwargs)
            )
            row.append(errors(image[..., :3], fine["composite"][..., :3])[0])
        orders = ["" if previous is None else f"{math.log2(previous[k] / row[k]):.2f}" for k in (0, 2)]
        lines.append(harness.table_row([spv, f"{row[0]:.2e}", orders[0], f"{row[1]:.2e}", f"{row[2]:.2e}", orders[1]]))
        previous = row
    table = "\n".join(lines)
    print(table)
    (out / "preview_benchmark.md").write_text(table + "\n")
    (out / "preview_benchmark.json").write_text(json.dumps(rows, indent=2))
    sys.stdout.flush()
    os._exit(0)  # skip bpy's teardown noise


if __name__ == "__main__":
    main()
