"""The end-to-end slice that ``make demo`` runs.

An analytic field is written as .npy, imported (OpenVDB file + Volume object
+ TF material), rendered with the GPU preview (checked against the CPU
reference integral) and with F12 in the VolViz engine and in Cycles in the
default look (emission-absorption, the same in both), then in the scattering
style with Cycles and Mitsuba 3 from the same scene, and written to a folder
with a side-by-side picture and a report.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import bpy
import numpy as np

from ..addon.bridge.cycles_render import CyclesSettings, configure_cycles, render_cycles
from ..addon.bridge.image_files import save_png
from ..addon.bridge.import_grid import import_grid
from ..addon.bridge.preview_render import render_object_preview
from ..addon.bridge.render_setup import render_with_engine
from ..addon.bridge.scene_setup import add_camera, reset_to_empty_scene, set_world_color
from ..addon.bridge.tf_settings import transfer_function_of
from ..core.analytic_fields import gaussian_blobs
from ..core.camera import frame_points
from ..core.defaults import STYLE
from ..core.preview_settings import PreviewSettings
from ..core.progress import ProgressBar
from ..core.raymarch_reference import integrate_emission_absorption
from ..core.terminal import captured_output
from ..gpu_shaders.gpu_context import init_gpu
from ..reference import image_metrics
from ..reference.mitsuba_render import render_mitsuba
from ..reference.mitsuba_scene import ReferenceScene

# Extinction at the top of the value range (1/m): optical depth ~6 through the biggest blob.
DEMO_MAX_EXTINCTION = 12.0
# The blobs fill the inner ~65 % of the box; the camera frames that part.
FRAMED_FRACTION = 0.65


def blob_scene(scene, out: Path, grid_size: int, resolution: int):
    """The demo's scene in ``scene``: three Gaussian blobs written as .npy, imported as an
    OpenVDB volume with the cool-to-warm TF, a camera framing them, a white world.
    Returns (object, volume, camera)."""
    field = gaussian_blobs((grid_size,) * 3, size=2.0)
    npy_path = out / "blobs.npy"
    np.save(npy_path, field.data)
    result = import_grid(
        npy_path,
        out / "blobs.vdb",
        voxel_size=field.voxel_size[0],
        origin=field.index_to_world[:3, 3],
        field_name="density",
        preset="cool_to_warm",
        collection=scene.collection,
    )
    obj = bpy.data.objects[result.object_name]
    obj.volviz.max_extinction = DEMO_MAX_EXTINCTION  # rebuilds the material from the TF
    camera = frame_points(FRAMED_FRACTION * result.volume.world_corners(), resolution, resolution)
    add_camera(scene, camera)
    set_world_color(scene, (1.0, 1.0, 1.0), 1.0)
    return obj, result.volume, camera


def run_demo(out_dir, grid_size: int = 64, resolution: int = 256, samples: int = 64) -> dict:
    """The demo: the default look (emission-absorption) in the preview and in Cycles, then the
    scattering style in Cycles against Mitsuba, from one scene."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    timings = {}
    stages = ("import", "preview", "cpu reference", "cycles emission", "cycles scattering", "mitsuba", "report")
    with ProgressBar("demo", len(stages)) as bar:
        t = time.perf_counter()
        scene = reset_to_empty_scene()
        obj, volume, camera = blob_scene(scene, out, grid_size, resolution)
        voxel = volume.voxel_size[0]
        timings["import"] = time.perf_counter() - t
        bar.update(1)

        gpu_info = init_gpu()
        settings = PreviewSettings(samples_per_voxel=2.0)
        t = time.perf_counter()
        preview = render_object_preview(obj, camera, settings)
        timings["preview"] = time.perf_counter() - t
        preview_f12 = render_with_engine(scene)[..., :3]  # F12 with the VolViz engine: over the world
        bar.update(2)

        tf = transfer_function_of(obj.volviz)
        t = time.perf_counter()
        cpu_ref = integrate_emission_absorption(volume, tf, camera, max_step=voxel / 4.0)
        timings["cpu_reference"] = time.perf_counter() - t
        bar.update(3)

        # The default look in Cycles: the emission style, what the preview shows.
        reference_scene = ReferenceScene(volume, tf, camera, environment=(1.0, 1.0, 1.0))
        configure_cycles(scene, reference_scene.effects, CyclesSettings(samples=samples))
        blend = (out / "demo.blend").resolve()
        blend.unlink(missing_ok=True)  # no demo.blend1 backups piling up on reruns
        with captured_output():  # Blender's "Saved as" line, between the progress bar's
            bpy.ops.wm.save_as_mainfile(filepath=str(blend))
        t = time.perf_counter()
        cycles_emission = render_cycles(scene)[..., :3]
        timings["cycles_emission"] = time.perf_counter() - t
        cycles_emission_seed1 = _cycles_with_seed(scene, reference_scene, samples, seed=1)
        bar.update(4)

        # The scattering style: lit by the white world, checked against Mitsuba.
        obj.volviz.style = "scattering"  # rebuilds the material
        configure_cycles(scene, reference_scene.effects, CyclesSettings(samples=samples))
        t = time.perf_counter()
        cycles = render_cycles(scene)[..., :3]
        timings["cycles_scattering"] = time.perf_counter() - t
        obj.volviz.style = STYLE
        bar.update(5)

        t = time.perf_counter()
        mitsuba = render_mitsuba(reference_scene, spp=samples, seed=0)
        timings["mitsuba"] = time.perf_counter() - t
        mitsuba_seed1 = render_mitsuba(reference_scene, spp=samples, seed=1)
        bar.update(6)

        images = {
            "preview.png": preview_f12,
            "cycles_emission.png": cycles_emission,
            "cycles.png": cycles,
            "mitsuba.png": mitsuba,
        }
        for name, image in images.items():
            save_png(out / name, image)
        rows = (np.concatenate([preview_f12, cycles_emission], axis=1), np.concatenate([cycles, mitsuba], axis=1))
        save_png(out / "side_by_side.png", np.concatenate(rows, axis=0))
        metrics = {
            "preview_vs_cpu_reference": image_metrics.compare(preview, cpu_ref),
            "preview_vs_cycles_emission": image_metrics.compare(preview_f12, cycles_emission),
            "cycles_emission_seed0_vs_seed1": image_metrics.compare(cycles_emission, cycles_emission_seed1),
            "cycles_vs_mitsuba": image_metrics.compare(cycles, mitsuba),
            "mitsuba_seed0_vs_seed1": image_metrics.compare(mitsuba, mitsuba_seed1),
        }
        report = {
            "command": "demo",
            "inputs": {
                "field": "three Gaussian blobs",
                "grid": [grid_size] * 3,
                "resolution": resolution,
                "samples": samples,
            },
            "outputs": {
                name: str(out / name) for name in (*images, "side_by_side.png", "report.md", "blobs.vdb", "demo.blend")
            },
            "grids": [volume.stats().as_dict()],
            "gpu": gpu_info.as_dict(),
            "effects": reference_scene.effects.describe(),
            "preview_step": settings.step_length(volume),
            "metrics": metrics,
            "timings": timings,
        }
        (out / "report.md").write_text(_report_markdown(report))
        (out / "report.json").write_text(json.dumps(report, indent=2))
        bar.update(7)
    return report


def _cycles_with_seed(scene, reference_scene, samples: int, seed: int) -> np.ndarray:
    """One more Cycles render with another seed: the run-to-run noise beside a difference."""
    configure_cycles(scene, reference_scene.effects, CyclesSettings(samples=samples, seed=seed))
    return render_cycles(scene)[..., :3]


def _report_markdown(report: dict) -> str:
    t, m = report["timings"], report["metrics"]
    lines = [
        "# VolViz demo report",
        "",
        "![preview | Cycles emission / Cycles scattering | Mitsuba](side_by_side.png)",
        "",
        "Top, the default look in both renderers: F12 with the VolViz engine (the GPU preview, "
        "emission-absorption) and Cycles with the emission style, both over the white world. "
        "Bottom, the scattering style: Cycles and Mitsuba 3 `volpath` render the same "
        "single-scattering medium (albedo = TF colour, extinction from the TF) lit by the white "
        "constant environment.",
        "",
        f"GPU: {report['gpu']['renderer']} ({report['gpu']['backend']}). "
        f"Grid {report['inputs']['grid']}, image {report['inputs']['resolution']}^2, "
        f"{report['inputs']['samples']} samples per pixel. Effects: {report['effects']}.",
        "",
        "| stage | seconds |",
        "|---|---|",
        *[f"| {k} | {v:.3f} |" for k, v in t.items()],
        "",
        "| comparison | RMSE | max abs | mean a | mean b |",
        "|---|---|---|---|---|",
        *[
            f"| {k} | {v['rmse']:.5f} | {v['max_abs']:.5f} | {v['mean_a']:.5f} | {v['mean_b']:.5f} |"
            for k, v in m.items()
        ],
        "",
        "`mitsuba_seed0_vs_seed1` and `cycles_emission_seed0_vs_seed1` are Monte Carlo noise alone: "
        "a difference of the same order means the renderers agree within noise.",
    ]
    return "\n".join(lines) + "\n"
