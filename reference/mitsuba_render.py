"""Render a ReferenceScene with Mitsuba 3."""

from __future__ import annotations

import functools
import importlib.util

import numpy as np

from ..core.errors import VolVizError
from .mitsuba_scene import ReferenceScene, film_factors, scene_dict

PREFERRED_VARIANTS = ("llvm_ad_rgb", "scalar_rgb")


@functools.cache
def mitsuba_missing() -> str | None:
    """Why the Mitsuba check cannot run in this Blender (None: it can). Cheap: the panel
    asks on every redraw, and Mitsuba is imported only by the check itself."""
    if importlib.util.find_spec("mitsuba") is None or importlib.util.find_spec("drjit") is None:
        return "Mitsuba 3 is not installed in Blender's Python (pip install mitsuba==3.9.1)"
    return None


def mitsuba_module(variant: str | None = None):
    """Mitsuba with a variant set (LLVM first; it needs libLLVM 19 on this machine)."""
    try:
        import mitsuba as mi
    except ImportError:
        raise VolVizError("Mitsuba 3 is not installed (pip install mitsuba==3.9.1)", element="reference") from None
    if mi.variant() is None or (variant and mi.variant() != variant):
        wanted = (variant,) if variant else PREFERRED_VARIANTS
        for name in wanted:
            if name in mi.variants():
                mi.set_variant(name)
                break
        else:
            raise VolVizError(f"none of the Mitsuba variants {wanted} is available", element="reference")
    return mi


def render_mitsuba(
    scene: ReferenceScene, spp: int = 64, seed: int = 0, variant: str | None = None, max_depth: int | None = None
) -> np.ndarray:
    """(height, width, 3) float32 linear RGB, row 0 at the top; ``max_depth`` overrides the
    depth the scene's effects ask for."""
    mi = mitsuba_module(variant)
    fx, fy = film_factors(scene.camera)
    # Non-square pixels: a finer film of square ones, each camera pixel the box of its
    # fx x fy film pixels, with at least spp samples in all.
    film_spp = max(1, -(-spp // (fx * fy)))
    loaded = mi.load_dict(scene_dict(scene, film_spp, seed, max_depth))
    image = np.array(mi.render(loaded, spp=film_spp, seed=seed), dtype=np.float64)
    height, width = scene.camera.height, scene.camera.width
    return image.reshape(height, fy, width, fx, -1).mean(axis=(1, 3)).astype(np.float32)
