"""The GPU preview of one volume into an image, as ``volviz preview`` and ``volviz.preview``
make it (runs in the Blender session: the GPU's textures and shaders).

``render_preview`` takes what the options describe (the volume, its transfer function, a
camera, the preview's settings, the texture precision, the legends) and returns the image
and what drew it; the command line and the library build those values from their options
with the same functions (``preview_camera``, ``preview_lighting``, ``preview_legends``)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..core.camera import DEFAULT_FOV_X, DEFAULT_VIEW_DIRECTION, view_camera
from ..core.errors import OptionError
from ..core.lighting import Light, Lights

PREVIEW_SIZE = (512, 512)


@dataclass
class PreviewResult:
    """An image of the preview (``(height, width, 4)`` linear RGB and alpha, premultiplied,
    row 0 at the top) and what drew it: the level and precision of the texture, the GPU,
    the seconds of the upload and of one frame (the shader compiled before), and of a
    sparse volume its bricks."""

    image: np.ndarray
    level: int
    precision: str
    gpu: dict
    timings: dict
    sparse: dict | None = None
    stereo: tuple | None = field(default=None, repr=False)


def preview_camera(
    volume, width=None, height=None, *, eye=None, target=None, up=(0.0, 0.0, 1.0), view=None, fov=None, ortho=None
):
    """The camera of the preview's view options: by default one that frames the volume from
    ``view`` (the direction from its centre to the camera), ``fov`` degrees wide."""
    return view_camera(
        volume.world_corners(),
        PREVIEW_SIZE[0] if width is None else int(width),
        PREVIEW_SIZE[1] if height is None else int(height),
        eye=eye,
        target=target,
        up=up,
        direction=view if view is not None else DEFAULT_VIEW_DIRECTION,
        fov_x=math.radians(fov) if fov is not None else DEFAULT_FOV_X,
        ortho_width=ortho,
    )


def key_light(camera) -> Lights:
    """The lit preview's default: one sun over the viewer's left shoulder (from behind the
    camera, above, left)."""
    right, up, back = (camera.camera_to_world[:3, c] for c in range(3))
    return Lights((Light("sun", tuple(-(up - 0.5 * right + 0.7 * back)), 3.0),))


def check_lighting(mode: str, shaded: bool, lit: bool) -> None:
    """Shading and lights light the composite mode only, and not both at once."""
    if shaded and lit:
        raise OptionError("--shading and --lit are two lightings: choose one", element="--lit")
    if (shaded or lit) and mode != "composite":
        raise OptionError(f"--shading and --lit light the composite mode, not --mode {mode}", element="--mode")


def preview_legends(volume, tf, camera, legend=False, scale_bar=False, title=None, corner=None):
    """The colour bar (of the grid's TF, titled with its name and units) and the scale bar
    (at the volume's centre, in the file's lengths: its magnification divided out) laid out
    to fit the image as the renders' and the viewport's are; a ``LegendLayout`` (its notes
    say what had no room)."""
    from ..core.legend import ColorBarSpec, file_units_per_pixel, lay_out, scale_bar_unit

    bars = []
    if legend:
        title = title or (f"{volume.field_name} ({volume.units})" if volume.units else volume.field_name)
        bars.append(ColorBarSpec(tf, title))
    units = None
    if scale_bar:
        units = file_units_per_pixel(camera, volume.world_corners().mean(axis=0), volume.magnification)
    unit = scale_bar_unit(getattr(volume, "world_unit", ""))  # particles kept in their file's Mpc: "10 Mpc"
    return lay_out((camera.width, camera.height), bars, units, corner or "top_right", unit=unit)


def _sparse_summary(resources) -> dict:
    volume = resources.volume
    return {
        "stored_bricks": len(volume.coords),
        "brick_fill": volume.fill,
        "texture_bytes": resources.volume_tex_bytes,
        "dense_bytes": volume.dense_bytes,
    }


def read_for_preview(path, grid=None):
    """A .vdb file's grid as the preview draws it (dense, or a cloud's stored bricks)."""
    from ..addon.bridge.vdb_read import read_vdb_preview
    from ..gpu_shaders.gpu_context import init_gpu

    init_gpu()  # the GPU's texture limit chooses between a dense texture and a brick atlas
    return read_vdb_preview(path, grid, progress=True)


def render_preview(
    volume, tf, camera, settings, texture: str = "auto", legends=None, stereo=None, timed: bool = True
) -> PreviewResult:
    """The preview of ``volume`` through ``tf`` seen by ``camera`` with ``settings`` (a
    ``PreviewSettings``); ``legends`` (a ``LegendLayout``) laid over it; ``stereo``: the
    eyes' separation of a parallel pair (the result's ``stereo`` holds (left, right), its
    image the pair side by side). ``timed``: the frame drawn once more after the shader's
    compile, so that its time is the frame's alone (and the lit preview's shadow volume
    again, for its own); off, one frame (the library's: the image is what is wanted)."""
    from ..addon.bridge.legends import composite_into
    from ..addon.bridge.preview_render import preview_resources
    from ..gpu_shaders.gpu_context import init_gpu
    from ..gpu_shaders.raymarch import render_offscreen

    info = init_gpu()
    t = time.perf_counter()
    resources, level = preview_resources(volume, tf, texture)
    upload = time.perf_counter() - t
    if timed:
        render_offscreen(resources, camera, settings)  # compiles the variant; not timed
    t = time.perf_counter()
    image = render_offscreen(resources, camera, settings)
    timings = {"upload": upload, "render": time.perf_counter() - t}
    if timed and settings.lit is not None:
        # The transmittance volume again (the frame above reused it): its recompute's cost.
        resources.clear_shadow()
        t = time.perf_counter()
        render_offscreen(resources, camera, settings)
        timings["shadow_volume"] = max(time.perf_counter() - t - timings["render"], 0.0)
    pair = None
    if stereo is not None:
        from ..core import stereo as stereo_images
        from ..gpu_shaders.raymarch import render_stereo

        if not (math.isfinite(stereo) and stereo > 0):
            reason = f"--stereo takes the eyes' separation in world units (> 0), got {stereo}"
            raise OptionError(reason, element="--stereo")
        left, right = render_stereo([(resources, np.eye(4), settings)], camera, stereo)
        if legends:
            left, right = composite_into(left, legends), composite_into(right, legends)
        pair = (left, right)
        image = stereo_images.side_by_side(left, right)
    elif legends:
        image = composite_into(image, legends)
    return PreviewResult(
        image=image,
        level=level,
        precision=resources.precision,
        gpu=info.as_dict(),
        timings=timings,
        sparse=_sparse_summary(resources) if resources.sparse else None,
        stereo=pair,
    )
