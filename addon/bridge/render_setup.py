"""The engine a scene renders its VolViz volumes with, set up to show what the preview
shows: what a saved scene is left with (``volviz import-grid --blend``, ``bake --blend``,
the import dialogs), set up as ``volviz render --engine`` sets it; and the render presets
(Draft, Preview, Final) that choose samples, size and denoising for frames to look at."""

from __future__ import annotations

import numpy as np

from ...core import defaults
from ...core.errors import VolVizError
from ...core.render_choices import DEFAULT_ENGINE, ENGINE_NAMES, RENDER_PRESETS, RenderPreset  # noqa: F401
from .cycles_render import CyclesSettings, configure_cycles
from .eevee_render import ENGINE_ID as EEVEE_ID
from .eevee_render import EeveeSettings, configure_eevee
from .frame_output import pin_linear_output, render_still, use_engine

PREVIEW_ENGINE_ID = "VOLVIZ"  # the VolViz engine's bl_idname (preview_engine.VOLVIZ_RE_preview)
CYCLES_ID = "CYCLES"
# Our engine names -> Blender's engine IDs.
ENGINES = {"preview": PREVIEW_ENGINE_ID, "cycles": CYCLES_ID, "eevee": EEVEE_ID}
assert tuple(ENGINES) == ENGINE_NAMES


def cycles_settings(preset: RenderPreset, seed: int = 0) -> CyclesSettings:
    """Cycles' settings of a render preset: its samples, denoising and volume mode."""
    step = preset.volume_step_rate
    return CyclesSettings(
        samples=preset.samples, seed=seed, denoise=preset.denoise, biased_volumes=step is not None,
        volume_step_rate=step or 1.0,
    )  # fmt: skip


def engine_of(scene) -> str | None:
    """Our name of the scene's render engine, None for one VolViz does not set up (Workbench)."""
    return next((name for name, engine_id in ENGINES.items() if engine_id == scene.render.engine), None)


def set_up_engine(scene, engine: str | None = None, preset: str | None = None, seed: int = 0) -> str | None:
    """Set ``scene`` up to render its VolViz volumes with ``engine`` ('preview': the VolViz
    engine, 'cycles', 'eevee'; None: the engine it has) as the preview shows them, with the
    ``preset``'s samples, size and denoising (None: defaults.RENDER_SPP samples, no
    denoising, the size as it is). The engine set up, or None (an engine VolViz leaves alone)."""
    from .scene_snapshot import render_effects

    engine = engine or engine_of(scene)
    if engine is None:
        return None
    if engine not in ENGINES:
        raise VolVizError(f"unknown engine {engine!r} (known: {', '.join(ENGINES)})", element="engine")
    if preset is not None and preset not in RENDER_PRESETS:
        raise VolVizError(f"unknown render preset {preset!r} (known: {', '.join(RENDER_PRESETS)})", element="preset")
    chosen = RENDER_PRESETS.get(preset)
    samples = chosen.samples if chosen else defaults.RENDER_SPP
    if chosen is not None:
        scene.render.resolution_percentage = chosen.percentage
    if engine == "preview":
        use_engine(scene, PREVIEW_ENGINE_ID)
        pin_linear_output(scene)
    elif engine == "cycles":
        settings = cycles_settings(chosen, seed) if chosen else CyclesSettings(samples=samples, seed=seed)
        configure_cycles(scene, render_effects(scene), settings)
    else:
        configure_eevee(scene, EeveeSettings(samples=samples))
    return engine


def render_with_engine(scene) -> np.ndarray:
    """F12 with the VolViz engine, as the interface runs it (``bpy.ops.render.render``):
    (height, width, 4) float32 linear RGBA of the scene camera's view, row 0 at the top.
    The scene's engine is put back afterwards."""
    saved = scene.render.engine
    use_engine(scene, PREVIEW_ENGINE_ID)
    try:
        return render_still(scene)
    finally:
        use_engine(scene, saved)
