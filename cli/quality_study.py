"""``volviz study``: what each quality knob costs in time and buys in accuracy, measured here.

Each sweep runs one knob over its values (and its variants) against a converged
reference that does not share the code under test where one exists:

* ``preview``: samples per voxel of the GPU ray-march, for post-classification
  with and without opacity correction, pre-classification, pre-integration and
  jitter; against the CPU emission-absorption integral (numpy, post-classified)
  at a quarter of the finest step swept. Errors in linear premultiplied radiance.
* ``sph``: the resampling grid's resolution and the kernel, on SPH particles
  sampling an analytic Gaussian cloud; errors of the grid (trilinear) against
  the analytic density at fixed random points, and the grid's mass error.
* ``fe``: the resampling grid's resolution on two jittered hexahedral meshes of
  an analytic field; errors of the grid (trilinear) against the field.
* ``texture``: the preview's texture precision (float32, half, normalised 16-bit and 8-bit)
  over samples per voxel, against the preview sweep's CPU reference of the float32 data:
  what each compact format adds to the step's error, and the bytes it takes on the GPU.
* ``lighting``: the preview's lighting. The shaded composite over samples per
  voxel, gradients on the fly and from a texture, against the CPU shaded integral
  (``core/lit_reference.py``); the lit preview (a sun and the world, g = 0.3) over the shadow
  volume's resolution at 1, 2 and 4 samples per voxel, against the CPU single-scattering
  integral whose shadows are marched exactly from every sample.
* ``cycles`` / ``mitsuba``: samples per pixel of the demo's scene (single
  scattering under a white sky); against the same renderer at 8x the largest
  count (its own noise is then 1/sqrt(8) of the best point's, stated in the report).

Writes a CSV and a plot per sweep, ``study.md`` and ``study.json`` (see
``reference/study_report.py``), and a copy of ``study.json`` in the extension's
user folder, which the quality presets in the panel read.
"""

from __future__ import annotations

import os
import platform
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.ndimage import map_coordinates

from ..addon.bridge.study_record import record_for_presets
from ..core import analytic_fields
from ..core.camera import frame_points
from ..core.errors import VolVizError
from ..core.fe_mesh import FEMesh
from ..core.particles import Particles
from ..core.preview_settings import PreviewSettings
from ..core.progress import ProgressBar
from ..core.raymarch_reference import integrate_emission_absorption
from ..core.scan_convert import plan_scan
from ..core.sph_deposit import DepositSettings, plan_deposit
from ..core.sph_estimates import scatter_sum_at
from ..core.sph_grid import make_grid, support_bounds
from ..core.timing import timed
from ..core.transfer_function import COOL_TO_WARM, from_relative
from ..reference import image_metrics
from ..reference.study_report import Measurement, Sweep, save_study

SWEEPS = ("preview", "texture", "lighting", "sph", "fe", "cycles", "mitsuba")
REFERENCE_SAMPLE_FACTOR = 8


@dataclass(frozen=True)
class StudySize:
    """How big each sweep's input is and which knob values it tries."""

    repeats: int
    preview_grid: int
    preview_pixels: int
    preview_spv: tuple
    lighting_grid: int
    lighting_pixels: int
    shadow_resolutions: tuple
    sph_lattice: int
    sph_resolutions: tuple
    sph_kernels: tuple
    fe_meshes: tuple
    fe_resolutions: tuple
    render_grid: int
    render_pixels: int
    samples: tuple
    error_points: int


FULL = StudySize(
    repeats=3,
    preview_grid=128,
    preview_pixels=256,
    preview_spv=(0.25, 0.5, 1.0, 2.0, 4.0, 8.0),
    lighting_grid=48,
    lighting_pixels=96,
    shadow_resolutions=(6, 12, 24, 48),
    sph_lattice=64,
    sph_resolutions=(16, 24, 32, 48, 64, 96, 128),
    sph_kernels=("cubic", "quintic", "wendland_c2", "wendland_c4", "wendland_c6"),
    fe_meshes=(12, 32),
    fe_resolutions=(8, 16, 24, 32, 48, 64, 96, 128),
    render_grid=48,
    render_pixels=128,
    samples=(1, 2, 4, 8, 16, 32, 64, 128),
    error_points=200_000,
)
QUICK = StudySize(
    repeats=1,
    preview_grid=48,
    preview_pixels=96,
    preview_spv=(0.5, 1.0, 2.0, 4.0),
    lighting_grid=20,
    lighting_pixels=32,
    shadow_resolutions=(5, 10, 20),
    sph_lattice=24,
    sph_resolutions=(12, 24, 48),
    sph_kernels=("cubic", "wendland_c2"),
    fe_meshes=(8,),
    fe_resolutions=(8, 16, 32),
    render_grid=24,
    render_pixels=48,
    samples=(1, 4, 16),
    error_points=20_000,
)

# The preview sweep's TF: the demo's colours with a dense band at mid range, so that
# classification and step length both matter (a smooth ramp hides their differences).
PREVIEW_EXTINCTION = ((0.0, 0.0), (0.1, 0.0), (0.45, 0.15), (0.5, 1.0), (0.55, 0.15), (1.0, 0.5))
PREVIEW_MAX_EXTINCTION = 12.0
PREVIEW_VARIANTS = {
    "post-classified, opacity-corrected": {},
    "post-classified, no opacity correction": {"opacity_correction": False},
    "pre-classified": {"pre_classification": True},
    "pre-integrated": {"pre_integration": True},
    "post-classified + jitter": {"jitter": True},
}
FE_FIELD = "sin(3x) cos(2y) + z^2"


def _fe_field(x):
    return np.sin(3.0 * x[..., 0]) * np.cos(2.0 * x[..., 1]) + x[..., 2] ** 2


def _image_errors(rgb, reference) -> dict:
    return {"rmse": image_metrics.rmse(rgb, reference), "max": image_metrics.max_abs(rgb, reference)}


def planned_measurements(size: StudySize, names) -> int:
    counts = {
        "preview": len(PREVIEW_VARIANTS) * len(size.preview_spv) + 1,
        "texture": len(TEXTURE_PRECISIONS) * len(size.preview_spv) + 1,
        "lighting": 2 * len(size.preview_spv) + len(LIT_SPV) * len(size.shadow_resolutions) + 2,
        "sph": len(size.sph_kernels) * len(size.sph_resolutions),
        "fe": len(size.fe_meshes) * len(size.fe_resolutions),
        "cycles": len(size.samples) + 1,
        "mitsuba": len(size.samples) + 1,
    }
    return sum(counts[n] for n in names)


def _preview_scene(size: StudySize):
    """The preview and texture sweeps' input: (volume, TF, camera, voxel, reference step,
    the CPU reference image's RGB) for three Gaussian blobs and a TF with a dense band."""
    volume = analytic_fields.gaussian_blobs((size.preview_grid,) * 3, size=2.0)
    tf = from_relative((0.0, 1.0), COOL_TO_WARM, PREVIEW_EXTINCTION, PREVIEW_MAX_EXTINCTION)
    camera = frame_points(0.65 * volume.world_corners(), size.preview_pixels, size.preview_pixels)
    voxel = min(volume.voxel_size)
    reference_step = voxel / (4.0 * max(size.preview_spv))
    reference = integrate_emission_absorption(volume, tf, camera, max_step=reference_step)[..., :3]
    return volume, tf, camera, voxel, reference_step, reference


def preview_sweep(size: StudySize, tick) -> Sweep:
    from ..gpu_shaders.raymarch import VolumeResources, render_offscreen

    volume, tf, camera, voxel, reference_step, reference = _preview_scene(size)
    px = size.preview_pixels
    tick()
    resources = VolumeResources.create(volume, tf)
    sweep = Sweep(
        name="preview",
        title="Preview ray-march: samples per voxel",
        knob="samples per voxel",
        metrics={
            "rmse": "RMSE of linear premultiplied RGB against the reference",
            "max": "largest per-channel difference in linear RGB",
        },
        primary="rmse",
        reference=f"CPU emission-absorption integral (numpy, post-classified, midpoint rule) at "
        f"1/{voxel / reference_step:g} voxel steps",
        setup=f"three Gaussian blobs on {size.preview_grid}^3, {px}x{px} pixels, a TF with a dense mid-range band, "
        "early termination at 1e-4, empty-space skipping on",
        converging=("post-classified, opacity-corrected", "pre-integrated"),
    )
    for variant, options in PREVIEW_VARIANTS.items():
        for spv in size.preview_spv:
            settings = PreviewSettings(samples_per_voxel=spv, **options)
            wall, cpu, image = timed(lambda s=settings: render_offscreen(resources, camera, s), size.repeats)
            rgb = np.asarray(image, np.float64)[..., :3]
            sweep.measurements.append(Measurement(variant, spv, wall, cpu, _image_errors(rgb, reference)))
            tick()
    return sweep


# The texture sweep's formats (core.texture_precision), as the panel's Texture names them.
TEXTURE_PRECISIONS = {
    "float32": "float 32-bit",
    "half": "half float (16-bit)",
    "unorm16": "normalised 16-bit",
    "unorm8": "normalised 8-bit",
}


def texture_sweep(size: StudySize, tick) -> Sweep:
    from ..core.texture_precision import PRECISIONS
    from ..gpu_shaders.raymarch import VolumeResources, render_offscreen

    volume, tf, camera, voxel, reference_step, reference = _preview_scene(size)
    px = size.preview_pixels
    tick()
    sweep = Sweep(
        name="texture",
        title="Preview texture precision: samples per voxel",
        knob="samples per voxel",
        metrics={
            "rmse": "RMSE of linear premultiplied RGB against the reference",
            "max": "largest per-channel difference in linear RGB",
            "texture_mib": "the volume's texture on the GPU (MiB)",
        },
        primary="rmse",
        reference=f"CPU emission-absorption integral of the float32 data (numpy, post-classified, midpoint rule) "
        f"at 1/{voxel / reference_step:g} voxel steps",
        setup=f"three Gaussian blobs on {size.preview_grid}^3, {px}x{px} pixels, the preview sweep's TF, "
        "post-classified with opacity correction; each format normalised to the data's range",
        converging=("float 32-bit",),
    )
    for precision, variant in TEXTURE_PRECISIONS.items():
        resources = VolumeResources.create(volume, tf, precision)
        mib = volume.data.size * PRECISIONS[precision].bytes_per_voxel / 2**20
        for spv in size.preview_spv:
            settings = PreviewSettings(samples_per_voxel=spv)
            wall, cpu, image = timed(lambda s=settings, r=resources: render_offscreen(r, camera, s), size.repeats)
            errors = {**_image_errors(np.asarray(image, np.float64)[..., :3], reference), "texture_mib": mib}
            sweep.measurements.append(Measurement(variant, spv, wall, cpu, errors))
            tick()
    return sweep


LIT_SPV = (1.0, 2.0, 4.0)


def lighting_sweep(size: StudySize, tick) -> Sweep:
    from ..core.lighting import Light, Lights, Shading
    from ..core.lit_reference import shaded, single_scattering
    from ..gpu_shaders.raymarch import VolumeResources, render_offscreen

    volume = analytic_fields.gaussian_blobs((size.lighting_grid,) * 3, size=2.0)
    tf = from_relative((0.0, 1.0), COOL_TO_WARM, PREVIEW_EXTINCTION, PREVIEW_MAX_EXTINCTION)
    px = size.lighting_pixels
    camera = frame_points(0.65 * volume.world_corners(), px, px)
    voxel = min(volume.voxel_size)
    shading = Shading(gradient="central")
    lights = Lights((Light("sun", (0.45, -0.65, -0.6), 3.0),), world=(0.1, 0.1, 0.12), anisotropy=0.3)
    step = voxel / (2.0 * max(size.preview_spv))
    shaded_reference = integrate_emission_absorption(
        volume, tf, camera, max_step=step, lighting=shaded(volume, tf, shading)
    )[..., :3]
    tick()
    lit_step = voxel / (2.0 * max(LIT_SPV))
    lit_reference = integrate_emission_absorption(
        volume, tf, camera, max_step=lit_step, lighting=single_scattering(volume, tf, lights, step=voxel / 2.0)
    )[..., :3]
    tick()
    resources = VolumeResources.create(volume, tf)
    sweep = Sweep(
        name="lighting",
        title="Preview lighting: samples per voxel (shaded) and shadow resolution (lit)",
        knob="samples per voxel (shaded) or shadow voxels along the longest axis (lit)",
        metrics={
            "rmse": "RMSE of linear premultiplied RGB against the CPU reference",
            "max": "largest per-channel difference in linear RGB",
        },
        primary="rmse",
        reference=f"shaded: the CPU shaded integral at 1/{voxel / step:g} voxel steps; lit: the CPU single-"
        f"scattering integral at 1/{voxel / lit_step:g} voxel steps, shadows marched at 1/2 voxel from every sample",
        setup=f"three Gaussian blobs on {size.lighting_grid}^3, {px}x{px} pixels, the preview sweep's TF; shaded: "
        "headlight, the default coefficients; lit: a sun of 3 W/m^2, the world 0.1, g = 0.3",
        converging=("shaded, central differences",),
    )
    for variant, gradient in (("shaded, central differences", "central"), ("shaded, gradient texture", "texture")):
        for spv in size.preview_spv:
            settings = PreviewSettings(samples_per_voxel=spv, shaded=Shading(gradient=gradient))
            wall, cpu, image = timed(lambda s=settings: render_offscreen(resources, camera, s), size.repeats)
            rgb = np.asarray(image, np.float64)[..., :3]
            sweep.measurements.append(Measurement(variant, spv, wall, cpu, _image_errors(rgb, shaded_reference)))
            tick()
    for spv in LIT_SPV:
        for n in size.shadow_resolutions:
            settings = PreviewSettings(samples_per_voxel=spv, lit=Lights(lights.lights, lights.world, 0.3, n))

            def frame(s=settings):
                resources.clear_shadow()  # the time of a frame whose light changed: the shadow volume included
                return render_offscreen(resources, camera, s)

            wall, cpu, image = timed(frame, size.repeats)
            rgb = np.asarray(image, np.float64)[..., :3]
            variant = f"lit at {spv:g} spv (shadow recompute included)"
            sweep.measurements.append(Measurement(variant, n, wall, cpu, _image_errors(rgb, lit_reference)))
            tick()
    return sweep


def _trilinear(grid, values, points) -> np.ndarray:
    """The grid's trilinear interpolation at world points (what the renderers read)."""
    return map_coordinates(np.asarray(values, np.float64), grid.to_index(points).T, order=1, mode="nearest")


def sph_sweep(size: StudySize, tick) -> Sweep:
    from ..gpu_shaders.sph_deposit import resample_gpu

    sigma = 0.1
    pos, masses, h = analytic_fields.gaussian_lattice_particles(size.sph_lattice, sigma=sigma)
    particles = Particles(pos, masses, h)
    total = float(masses.sum())
    lo, hi = support_bounds(particles)
    rng = np.random.default_rng(7)
    points = rng.uniform(0.5 - 2.5 * sigma, 0.5 + 2.5 * sigma, (size.error_points, 3))
    exact = analytic_fields.gaussian_density(points, sigma=sigma)
    sums = {k: scatter_sum_at(points, pos, masses, h, k) for k in size.sph_kernels}
    sweep = Sweep(
        name="sph",
        title="SPH resampling: grid resolution and kernel",
        knob="voxels along the longest side",
        metrics={
            "l1": "mean |grid - rho| / mean rho at random points within 2.5 sigma (trilinear)",
            "l2": "RMS (grid - rho) / RMS rho at the same points",
            "l1_sph": "mean |grid - SPH sum| / mean rho: against sum_j m_j W(x - x_j, h) at the points",
            "mass": "|mass on the grid / particle mass - 1|",
        },
        primary="l1",
        converging_metric="l1_sph",
        reference=f"the analytic density of the Gaussian cloud the particles sample (sigma = {sigma}); "
        "l1_sph: the particles' own SPH density at the points (scipy cKDTree sum), which the grid converges to "
        "as it refines, while l1 levels off at the SPH estimate's own smoothing and particle noise",
        setup=f"{len(pos):,} particles on a jittered {size.sph_lattice}^3 lattice, m = rho dx^3, h = 1.2 dx, "
        "GPU pass with the default levels and sub-points, bounds = every particle's support",
        converging=tuple(size.sph_kernels),
    )
    for kernel in size.sph_kernels:
        settings = DepositSettings(kernel=kernel)
        for n in size.sph_resolutions:
            grid = make_grid(lo, hi, resolution=n)

            def resample(grid=grid, settings=settings):
                return resample_gpu(plan_deposit(particles, grid, ["density"], settings))[0]["density"]

            wall, cpu, density = timed(resample, size.repeats)
            values = _trilinear(grid, density, points)
            err = values - exact
            sweep.measurements.append(
                Measurement(
                    kernel,
                    n,
                    wall,
                    cpu,
                    {
                        "l1": float(np.abs(err).mean() / exact.mean()),
                        "l2": float(np.sqrt(np.mean(err**2) / np.mean(exact**2))),
                        "l1_sph": float(np.abs(values - sums[kernel]).mean() / exact.mean()),
                        "mass": abs(float(np.asarray(density, np.float64).sum()) * grid.voxel_volume / total - 1.0),
                    },
                )
            )
            tick()
    return sweep


def fe_sweep(size: StudySize, tick) -> Sweep:
    from ..gpu_shaders.scan_convert import scan_convert_gpu

    rng = np.random.default_rng(11)
    points = rng.uniform(0.1, 0.9, (size.error_points, 3))
    exact = _fe_field(points)
    sweep = Sweep(
        name="fe",
        title="FE scan conversion: grid resolution",
        knob="voxels along a side",
        metrics={
            "rms": "RMS (grid - f) at random points in [0.1, 0.9]^3 (trilinear)",
            "max": "largest |grid - f| at those points",
        },
        primary="rms",
        reference=f"the analytic field f = {FE_FIELD} the mesh's nodes carry",
        setup="jittered hexahedral meshes of the unit cube (interior nodes moved by up to 1/4 cell), "
        "GPU compute pass, grid over the unit cube",
        converging=tuple(f"{n}^3 hexahedra" for n in size.fe_meshes),
    )
    for cells_per_side in size.fe_meshes:
        nodes, hexes = analytic_fields.jittered_hex_mesh(cells_per_side, 0.25, seed=5)
        mesh = FEMesh(nodes, {"hexahedron": hexes}, {"hexahedron": np.arange(len(hexes))}, {"f": _fe_field(nodes)})
        for n in size.fe_resolutions:
            grid = make_grid(np.zeros(3), np.ones(3), resolution=n)

            def convert(grid=grid, mesh=mesh):
                return scan_convert_gpu(plan_scan(mesh, grid, ["f"]))[0]["f"]

            wall, cpu, values = timed(convert, size.repeats)
            err = _trilinear(grid, values, points) - exact
            sweep.measurements.append(
                Measurement(
                    f"{cells_per_side}^3 hexahedra",
                    n,
                    wall,
                    cpu,
                    {"rms": float(np.sqrt(np.mean(err**2))), "max": float(np.abs(err).max())},
                )
            )
            tick()
    return sweep


def _render_sweep(name: str, title: str, render, size: StudySize, tick, setup: str) -> Sweep:
    """Samples per pixel of one renderer: ``render(spp, seed)`` -> linear RGB."""
    render(size.samples[0], 1)  # untimed: kernels, scene upload
    reference_spp = REFERENCE_SAMPLE_FACTOR * max(size.samples)
    reference = np.asarray(render(reference_spp, 1000), np.float64)
    tick()
    sweep = Sweep(
        name=name,
        title=title,
        knob="samples per pixel",
        metrics={
            "rmse": "RMSE of linear RGB against the reference (Monte Carlo noise + bias)",
            "max": "largest per-channel difference in linear RGB",
        },
        primary="rmse",
        reference=f"the same renderer at {reference_spp} samples per pixel, another seed (its own noise is "
        f"1/sqrt({REFERENCE_SAMPLE_FACTOR}) of the best point's and adds to it in quadrature)",
        setup=setup,
        converging=("path tracing",),
    )
    for spp in size.samples:
        wall, cpu, image = timed(lambda s=spp: render(s, 0), 0)
        rgb = np.asarray(image, np.float64)
        sweep.measurements.append(Measurement("path tracing", spp, wall, cpu, _image_errors(rgb, reference)))
        tick()
    return sweep


def _render_scene(size: StudySize, folder: Path):
    from ..addon.bridge.scene_setup import reset_to_empty_scene
    from ..addon.bridge.tf_settings import transfer_function_of
    from .demo import blob_scene

    scene = reset_to_empty_scene()
    obj, volume, camera = blob_scene(scene, folder, size.render_grid, size.render_pixels)
    return scene, volume, transfer_function_of(obj.volviz), camera


def _render_setup(size: StudySize) -> str:
    return (
        f"the demo's blobs on {size.render_grid}^3, {size.render_pixels}x{size.render_pixels} pixels, "
        "single scattering (albedo = TF colour) under a white sky, CPU"
    )


def cycles_sweep(size: StudySize, tick, folder: Path) -> Sweep:
    from ..addon.bridge.cycles_render import CyclesSettings, configure_cycles, render_cycles
    from ..reference.mitsuba_scene import ReferenceScene

    scene, volume, tf, camera = _render_scene(size, folder)
    effects = ReferenceScene(volume, tf, camera).effects

    def render(spp, seed):
        configure_cycles(scene, effects, CyclesSettings(samples=spp, seed=seed))
        return render_cycles(scene)[..., :3]

    return _render_sweep("cycles", "Cycles: samples per pixel", render, size, tick, _render_setup(size))


def mitsuba_sweep(size: StudySize, tick, folder: Path) -> Sweep:
    from ..reference.mitsuba_render import render_mitsuba
    from ..reference.mitsuba_scene import ReferenceScene

    _, volume, tf, camera = _render_scene(size, folder)
    reference_scene = ReferenceScene(volume, tf, camera, environment=(1.0, 1.0, 1.0))

    def render(spp, seed):
        return render_mitsuba(reference_scene, spp=spp, seed=seed)

    return _render_sweep(
        "mitsuba", "Mitsuba 3 volpath: samples per pixel", render, size, tick, _render_setup(size) + " (LLVM)"
    )


def machine_description(gpu_renderer: str) -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{cpu}, {cores} cores, GPU: {gpu_renderer}"


def parse_only(text: str | None) -> tuple:
    if not text:
        return SWEEPS
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in SWEEPS]
    if unknown or not names:
        raise VolVizError(f"unknown sweep {', '.join(unknown)!r} (known: {', '.join(SWEEPS)})", element="--only")
    return names


def run_study(out, only: str | None = None, quick: bool = False) -> dict:
    """Run the sweeps ``only`` names (comma-separated; default all) and write the report to ``out``."""
    from ..gpu_shaders.gpu_context import init_gpu

    names = parse_only(only)
    size = QUICK if quick else FULL
    gpu = init_gpu()
    runners = {
        "preview": preview_sweep,
        "texture": texture_sweep,
        "lighting": lighting_sweep,
        "sph": sph_sweep,
        "fe": fe_sweep,
        "cycles": cycles_sweep,
        "mitsuba": mitsuba_sweep,
    }
    sweeps = []
    with (
        tempfile.TemporaryDirectory(prefix="volviz-study-") as tmp,
        ProgressBar("study" + (" --quick" if quick else ""), planned_measurements(size, names)) as bar,
    ):
        done = 0

        def tick():
            nonlocal done
            done += 1
            bar.update(done)

        for name in names:
            runner = runners[name]
            extra = (Path(tmp),) if name in ("cycles", "mitsuba") else ()
            sweeps.append(runner(size, tick, *extra))
    settings = {"quick": quick, "size": asdict(size), "sweeps": list(names)}
    paths = save_study(sweeps, out, machine_description(gpu.renderer), settings)
    record = record_for_presets(paths["study"])
    return {"paths": paths, "record": record, "sweeps": sweeps, "machine": machine_description(gpu.renderer)}


def describe_front(sweep: Sweep) -> list[str]:
    from ..reference.study_report import sweep_front

    return [
        f"{sweep.name}: {m.variant}, {sweep.knob} {m.value:g}: {m.seconds:.3g} s, "
        f"{sweep.primary} {m.errors[sweep.primary]:.3g}"
        for m in sweep_front(sweep)
    ]
