"""Final frames with Cycles on the CPU, set up for comparison with Mitsuba.

Defaults that would make a comparison meaningless are pinned: Standard view
transform, linear 32-bit EXR output, no adaptive sampling, no denoiser (unless a
frame to look at asks for OpenImageDenoise), a one-pixel box filter (Mitsuba's
``box``), a fixed seed.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from ...core.effects import Effects
from .frame_output import pin_linear_output, render_still, use_engine

# A box one pixel wide: each pixel averages its whole footprint, as Mitsuba's
# ``box`` filter does. (A 0.01 px box samples only the pixel centre: at a
# silhouette that differs from Mitsuba far beyond the noise.)
PIXEL_BOX_WIDTH = 1.0


@dataclass(frozen=True)
class CyclesSettings:
    samples: int = 64
    seed: int = 0
    threads: int = 0  # 0 = all cores
    # OpenImageDenoise (bundled with Blender) on the final image, with albedo and normal
    # guides: for frames to look at, never for a comparison (it biases the noise away).
    denoise: bool = False
    # Cycles' biased volumes: ray marching at volume_step_rate voxels a step, no octree of
    # majorants to build (a fixed cost of seconds), for frames to look at. None:
    # as the scene has it; a check asks for False (the unbiased null-scattering estimator).
    biased_volumes: bool | None = None
    volume_step_rate: float = 1.0


def set_volume_mode(scene, settings: CyclesSettings) -> None:
    """Cycles' volumes as ``settings`` ask: ray-marched at their step rate, unbiased (the
    step rate left as it is), or as the scene has them (``biased_volumes`` None)."""
    if settings.biased_volumes is not None:
        scene.cycles.volume_biased = settings.biased_volumes
        if settings.biased_volumes:
            scene.cycles.volume_step_rate = settings.volume_step_rate


def configure_cycles(scene, effects: Effects, settings: CyclesSettings) -> None:
    use_engine(scene, "CYCLES")
    cycles = scene.cycles
    cycles.device = "CPU"
    cycles.samples = settings.samples
    cycles.seed = settings.seed
    cycles.use_adaptive_sampling = False
    cycles.use_denoising = settings.denoise
    if settings.denoise:
        cycles.denoiser = "OPENIMAGEDENOISE"
        cycles.denoising_input_passes = "RGB_ALBEDO_NORMAL"
    cycles.volume_bounces = effects.cycles_volume_bounces
    cycles.max_bounces = max(effects.cycles_volume_bounces + 1, 1)
    cycles.transparent_max_bounces = 8
    cycles.sample_clamp_direct = 0.0
    cycles.sample_clamp_indirect = 0.0
    set_volume_mode(scene, settings)
    cycles.pixel_filter_type = "BOX"
    cycles.filter_width = PIXEL_BOX_WIDTH
    scene.render.film_transparent = False
    # Cycles builds its volume octree (the shader evaluated at 128^3 x 16 points: a fixed cost
    # of seconds, docs/benchmarks.md, "F12 with each engine") for each render it syncs;
    # persistent data keeps it over renders that change only samples, seed or camera (a
    # check's runs, an orbit's frames).
    scene.render.use_persistent_data = True
    scene.render.threads_mode = "FIXED" if settings.threads else "AUTO"
    if settings.threads:
        scene.render.threads = settings.threads
    pin_linear_output(scene)


@contextmanager
def unbiased_volumes(scene):
    """Cycles' unbiased volumes for the renders inside (a check's truth), whatever the scene
    is set to (a Draft preset ray-marches); the scene's own mode put back after."""
    saved = scene.cycles.volume_biased
    scene.cycles.volume_biased = False
    try:
        yield
    finally:
        scene.cycles.volume_biased = saved


def render_cycles(scene) -> np.ndarray:
    """Render the scene camera's view: (height, width, 4) float32 linear RGBA, row 0 at the top."""
    return render_still(scene)
