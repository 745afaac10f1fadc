"""An object's ``volviz`` settings as the preview's core values: its PreviewSettings (mode,
steps, clip box and planes, shading or lights, isosurfaces) and its SliceSettings."""

from __future__ import annotations

from .clip_planes import clip_planes_of, local_xy_plane
from .scene_lights import lights_of, shading_of
from .tf_settings import transfer_function_of

MAX_MORE_ISOSURFACES = 3  # with the threshold's, the preview's MAX_ISOSURFACES


def preview_settings_of(obj, volume, interactive: bool = False):
    """The core PreviewSettings of an object's ``volviz`` settings.

    volume : the Volume drawn (its box places the clip box);
    interactive : the view is moving: use the coarser 'While Moving' step.
    """
    import numpy as np

    from ...core.preview_settings import PreviewSettings, texture_box_planes

    settings = obj.volviz
    planes = ()
    if settings.use_clip_box:
        tex_to_world = np.array(obj.matrix_world) @ volume.unit_box_to_world()
        planes = texture_box_planes(tex_to_world, tuple(settings.clip_min), tuple(settings.clip_max))
    planes = (*planes, *clip_planes_of(settings))
    labels = settings.is_labels  # IDs: no empty-space table of TF ranges, no blended classification
    shaded = lit = None
    if settings.preview_mode == "composite" and not labels:
        import bpy

        scene = obj.users_scene[0] if obj.users_scene else bpy.context.scene
        if settings.lighting == "shaded":
            shaded = shading_of(scene, settings)
        elif settings.lighting == "lit":
            lit = lights_of(scene, settings)
    surfaces = isosurfaces_of(obj) if settings.preview_mode == "iso" and not labels else ()
    return PreviewSettings(
        empty_skip=not labels,
        isosurfaces=surfaces,
        mode=settings.preview_mode,
        samples_per_voxel=settings.interactive_samples_per_voxel if interactive else settings.samples_per_voxel,
        iso_value=settings.iso_value,
        shading=settings.shading,
        jitter=settings.jitter,
        clip_planes=planes,
        pre_classification=settings.classification == "pre" and not labels,
        pre_integration=settings.classification == "preintegrated" and not labels,
        additive=settings.additive,
        shaded=shaded,
        lit=lit,
    )


def isosurfaces_of(obj) -> tuple:
    """The preview's surfaces (value, rgb, opacity) when more than the threshold's opaque one
    is asked for: the threshold's (in the TF's colour, at Opacity) and every shown one of More
    Isosurfaces; () for the single opaque surface."""
    settings = obj.volviz
    more = [item for item in settings.more_isosurfaces if item.enabled][:MAX_MORE_ISOSURFACES]
    if not more and settings.iso_opacity >= 1.0:
        return ()
    rgb = tuple(float(c) for c in transfer_function_of(settings).classify([settings.iso_value])[0][0])
    surfaces = [(settings.iso_value, rgb, settings.iso_opacity)]
    return tuple(surfaces + [(item.value, tuple(item.color), item.opacity) for item in more])


def slice_settings_of(obj):
    """The core SliceSettings of an object's ``volviz`` settings, or None when it shows none."""
    from ...core.slice_settings import SliceSettings

    settings = obj.volviz
    if settings.slices == "orthogonal":
        return SliceSettings.orthogonal(tuple(settings.slice_point), settings.slice_opacity)
    if settings.slices == "multi":
        return SliceSettings.multi(int(settings.slice_axis), settings.slice_count, settings.slice_opacity)
    if settings.slices == "plane" and settings.slice_plane is not None:
        plane = local_xy_plane(settings.slice_plane)
        return SliceSettings(oblique=(plane,), opacity=settings.slice_opacity) if plane is not None else None
    return None
