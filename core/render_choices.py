"""The choices a saved scene and a render offer, by name, bpy-free (so the command line's
help lists them without starting Blender): the engines VolViz sets up, the looks (world and
key light) and the render presets (samples, size, denoising). ``addon.bridge`` applies them."""

from __future__ import annotations

from dataclasses import dataclass

# The engines VolViz sets up to show what the preview shows (addon.bridge.render_setup maps
# them to Blender's engine IDs).
ENGINE_NAMES = ("preview", "cycles", "eevee")
# The engine a saved scene renders with when none is chosen: final frames are Cycles'.
DEFAULT_ENGINE = "cycles"


@dataclass(frozen=True)
class RenderPreset:
    label: str
    description: str
    samples: int  # Cycles' and EEVEE's samples per pixel
    percentage: int  # of the scene's resolution
    denoise: bool  # OpenImageDenoise on Cycles' frames
    # Cycles' volumes ray-marched (its biased mode) at this many voxels a step, None: unbiased.
    volume_step_rate: float | None = None


RENDER_PRESETS = {
    "draft": RenderPreset(
        "Draft", "4 samples at half size, denoised, volumes ray-marched: a quick look", 4, 50, True, 1.0
    ),
    "preview": RenderPreset("Preview", "16 samples at full size, denoised, volumes ray-marched", 16, 100, True, 1.0),
    "final": RenderPreset("Final", "256 samples at full size, denoised, unbiased volumes", 256, 100, True),
}


@dataclass(frozen=True)
class Look:
    """A world and key light for a new scene: the world's constant colour (linear RGB,
    strength 1) and a sun of ``sun`` W/m^2 from above the camera (0: none)."""

    label: str
    description: str
    world: tuple
    sun: float


# The looks an import offers; "none" leaves the scene's world and lights as they are.
LOOKS = {
    "studio": Look("Studio", "A light grey world and a key sun from above the camera", (0.45, 0.45, 0.45), 2.0),
    "dark": Look("Dark Scientific", "A near-black world and a key sun: the data against the dark", (0.01,) * 3, 3.0),
}
LOOK_NONE = "none"
# Emission-absorption (the default style) shows the data against a near-black world; the light
# grey Studio world left a grey-ramp CT or dose with little contrast.
DEFAULT_LOOK = "dark"
