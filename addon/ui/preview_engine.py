"""The VolViz render engine: F12 and Render Animation through the GPU preview.

What the viewport shows is what renders: every VolViz volume the frame holds is
drawn by the viewport's own code (``preview_render.draw_with_slices``: the
ray-marcher in the object's mode, clip box and slices) at its fine step, through
the scene camera at the render size, for each view of Blender's multiview
(stereo pairs: each eye's camera matrix and lens shift from the engine), at each
frame of the range (volume movies, animated transfer functions, a moving camera:
all read from the evaluated depsgraph). This is the way to a MIP, isosurface or
slice film; Cycles and EEVEE render the emission-absorption and scattering styles.

Passes: Combined (premultiplied RGBA; over the world colour unless the film is
transparent) and, when the view layer asks for it, Depth: the distance along the
view axis to the isosurface (iso and distance-to-value modes), and
``BACKGROUND_DEPTH`` elsewhere, as Cycles writes for a volume (volumes have no
surface depth). ``volviz render --engine preview`` renders through this engine.
"""

from __future__ import annotations

import bpy
import numpy as np

from ...core.depth_of_field import lens_views
from ...core.errors import VolVizError
from ...gpu_shaders.gpu_context import init_gpu
from ...gpu_shaders.raymarch import VolumeResources, offscreen_layers
from ...gpu_shaders.volume_fit import fit_to_gpu
from ..bridge.object_settings import preview_settings_of
from ..bridge.preview_render import draw_with_slices, preview_resources
from ..bridge.render_setup import PREVIEW_ENGINE_ID
from ..bridge.scene_snapshot import camera_from_blender, world_color
from ..bridge.sequence_frames import steps_shown_at
from ..bridge.streamline_curves import drawn_lines, is_streamlines
from ..bridge.tf_settings import transfer_function_of
from ..bridge.vdb_read import read_vdb, read_vdb_preview
from ..bridge.volume_object import is_volviz_volume

ENGINE_ID = PREVIEW_ENGINE_ID
# Depth where no surface was hit: Blender's "infinitely far" Z (what Cycles writes there).
BACKGROUND_DEPTH = 1e10
NO_ORTHOGRAPHIC_DEPTH_OF_FIELD = (
    "an orthographic camera's depth of field is not drawn by the VolViz engine (every depth in focus); Cycles draws it"
)
# Blender's panels that every engine's users need (camera lens, world, dimensions shown by
# default); each lists the engines it is drawn for in COMPAT_ENGINES.
COMPATIBLE_PANELS = (
    "DATA_PT_lens",
    "DATA_PT_camera",
    "DATA_PT_camera_stereoscopy",
    "DATA_PT_camera_dof",
    "RENDER_PT_format",
    "RENDER_PT_frame_range",
    "RENDER_PT_stereoscopy",
    "RENDER_PT_color_management",
    "RENDER_PT_stamp",
    "VIEWLAYER_PT_layer_passes",
    "WORLD_PT_context_world",
)


def step_resources(obj, frame: int) -> VolumeResources | None:
    """The GPU volume an (evaluated) VolViz object shows at ``frame``: its file, or the
    sequence's step there (two steps blended for a slow-motion frame, as the viewport
    draws it), with the frame's transfer function. None outside a clipped sequence."""
    files, w = steps_shown_at(obj, frame)
    if not files:
        return None
    tf = transfer_function_of(obj.volviz)
    field = obj.volviz.field_name or None
    if len(files) == 1:  # one file: the viewport's texture precision; two blended: float32, one encoding
        return preview_resources(read_vdb_preview(files[0], field), tf, obj.volviz.texture_precision)[0]
    shown = [VolumeResources.create(fit_to_gpu(read_vdb(f, field)[0])[0], tf) for f in files]
    if len(shown) == 2:
        try:
            return shown[0].blended_with(shown[1], w)
        except ValueError:
            raise VolVizError("blending steps needs the same grid at both", path=files[1], element=obj.name) from None
    return shown[0]


def frame_drawable(depsgraph) -> list:
    """(object, (resources, object_to_world, settings)) of every VolViz volume the evaluated
    depsgraph renders at its frame, at the objects' fine (not interactive) step."""
    frame = depsgraph.scene.frame_current
    drawable = []
    for obj in depsgraph.objects:
        if not is_volviz_volume(obj):
            continue
        resources = step_resources(obj, frame)
        if resources is not None:
            settings = preview_settings_of(obj, resources.volume, interactive=False)
            drawable.append((obj, (resources, np.array(obj.matrix_world), settings)))
    return drawable


def frame_lines(depsgraph) -> list:
    """The polylines of every streamlines object the depsgraph renders (``drawn_lines``)."""
    lines = []
    for obj in depsgraph.objects:
        if is_streamlines(obj) and not obj.hide_render:
            lines += drawn_lines(obj)
    return lines


def render_view(drawable, camera, background, lines=()) -> tuple[np.ndarray, np.ndarray]:
    """(Combined (h, w, 4) RGBA, Depth (h, w)) of one view, row 0 at the top.

    background : linear RGB under the volumes (alpha 1 then), or None for a transparent film
    (premultiplied RGBA, as ``volviz preview`` writes). lines : streamlines drawn inside them."""
    rgba, ndc_depth = offscreen_layers(camera, lambda view, proj: draw_with_slices(drawable, view, proj, lines=lines))
    if background is not None:
        rgba[..., :3] += (1.0 - rgba[..., 3:]) * np.asarray(background, dtype=np.float32)
        rgba[..., 3] = 1.0
    return rgba, camera.view_depth(ndc_depth, BACKGROUND_DEPTH).astype(np.float32)


def thin_lens(camera_obj) -> tuple[float, float] | None:
    """(aperture radius, focus distance), world units, of a camera with depth of field on,
    as a thin lens takes them (the radius is half the focal length over the f-stop; the
    focus is the focus object's distance along the view axis, else the focus distance),
    or None."""
    dof = camera_obj.data.dof
    if not dof.use_dof:
        return None
    radius = camera_obj.data.lens * 1e-3 / (2.0 * max(dof.aperture_fstop, 1e-5))
    focus = dof.focus_distance
    if dof.focus_object is not None:
        c2w = np.array(camera_obj.matrix_world)
        target = np.array(dof.focus_object.matrix_world)[:3, 3]
        focus = abs(float(np.dot(target - c2w[:3, 3], -c2w[:3, 2] / np.linalg.norm(c2w[:3, 2]))))
    return radius, max(float(focus), 1e-6)


def _metadata(drawable) -> dict:
    fields = {}
    for obj, (resources, _matrix, settings) in drawable:
        shown = "x".join(str(n) for n in resources.volume.shape)
        fields[f"VolViz {obj.name}"] = (
            f"mode {settings.mode}, step {settings.step_length(resources.volume):.6g}, "
            f"{shown} voxels, {obj.volviz.field_name or 'first grid'}"
        )
    return fields


class VOLVIZ_RE_preview(bpy.types.RenderEngine):
    """F12 with the VolViz GPU preview: every mode, clip box and slices, stereo views."""

    bl_idname = ENGINE_ID
    bl_label = "VolViz Preview"
    bl_use_preview = False
    # A GPU context of its own for render() in the interface, whose renders run in a thread;
    # in the background (the command line, scripts) render() runs in the main thread with the
    # one gpu.init() made: the very context `volviz preview` draws in, so the two images are
    # the same (a context of its own differs by float rounding).
    bl_use_gpu_context = not bpy.app.background
    bl_use_postprocess = True

    def update_render_passes(self, scene=None, renderlayer=None):
        self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", "COLOR")
        if renderlayer.use_pass_z:
            self.register_pass(scene, renderlayer, "Depth", 1, "Z", "VALUE")

    def render(self, depsgraph):
        scene = depsgraph.scene
        try:
            self._render(depsgraph, scene)
        except VolVizError as err:
            self.report({"ERROR"}, f"VolViz: {err}")
            self.error_set(str(err))

    def _render(self, depsgraph, scene) -> None:
        if scene.camera is None:
            raise VolVizError("the scene has no camera to render through", element="camera")
        camera_obj = scene.camera.evaluated_get(depsgraph)  # at this frame of an animation
        lens = thin_lens(camera_obj)
        if lens is not None and camera_obj.data.type == "ORTHO":
            self.report({"WARNING"}, f"VolViz: {NO_ORTHOGRAPHIC_DEPTH_OF_FIELD}")
            lens = None
        init_gpu()
        self.update_stats("VolViz", "loading volumes")
        drawable = frame_drawable(depsgraph)
        lines = frame_lines(depsgraph)
        background = None if scene.render.film_transparent else world_color(scene)
        probe = camera_from_blender(scene, camera_obj, depsgraph=depsgraph)
        result = self.begin_result(0, 0, probe.width, probe.height, layer=depsgraph.view_layer.name)
        views = [view.name for view in result.views]
        try:
            for n, view in enumerate(views):
                if self.test_break():
                    return
                self.update_stats("VolViz", f"view {view or 'main'}: drawing {len(drawable)} volume(s)")
                camera = probe if len(views) == 1 else self._eye_camera(depsgraph, camera_obj, view)
                combined, depth = render_view(drawable, camera, background, lines)
                if lens is not None:  # the mean of pinholes over the aperture; Depth: the centre's
                    pinholes = lens_views(camera, *lens)
                    total = np.zeros_like(combined)
                    for pinhole in pinholes:
                        if self.test_break():
                            return
                        total += render_view(drawable, pinhole, background, lines)[0]
                    combined = total / len(pinholes)
                layer = result.layers[0]
                # Render results are stored bottom row first.
                layer.passes.find_by_name("Combined", view).rect.foreach_set(combined[::-1].ravel())
                depth_pass = layer.passes.find_by_name("Depth", view)
                if depth_pass is not None:
                    depth_pass.rect.foreach_set(np.ascontiguousarray(depth[::-1]).ravel())
                self.update_progress((n + 1) / len(views))
            for name, value in _metadata(drawable).items():
                result.stamp_data_add_field(name, value)
        finally:
            self.end_result(result)

    def _eye_camera(self, depsgraph, camera_obj, view: str):
        """One eye of a multiview render: the engine's camera matrix and lens shift for it."""
        self.active_view_set(view)
        spherical = self.use_spherical_stereo(camera_obj)
        return camera_from_blender(
            depsgraph.scene,
            camera_obj,
            depsgraph=depsgraph,
            camera_to_world=self.camera_model_matrix(camera_obj, use_spherical_stereo=spherical),
            shift_x=self.camera_shift_x(camera_obj, use_spherical_stereo=spherical),
        )


def _compatible_panels():
    for name in COMPATIBLE_PANELS:
        panel = getattr(bpy.types, name, None)
        if panel is not None and hasattr(panel, "COMPAT_ENGINES"):
            yield panel


def register_compatible_panels() -> None:
    for panel in _compatible_panels():
        panel.COMPAT_ENGINES.add(ENGINE_ID)


def unregister_compatible_panels() -> None:
    for panel in _compatible_panels():
        panel.COMPAT_ENGINES.discard(ENGINE_ID)


classes = (VOLVIZ_RE_preview,)
