"""Blender Volume objects backed by VolViz VDB files, and the mapping between
an object's ``volviz`` settings and the core TransferFunction."""

from __future__ import annotations

import json
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ...core import defaults
from ...core import transfer_function as tfm
from ...core.label_maps import LabelTable, palette_color
from ...core.transfer_function import FeatureBand, TransferFunction
from . import tf_widgets
from .cycles_material import Clip, build_volume_material, update_label_material, update_volume_material
from .scene_lights import lights_of, shading_of
from .vdb_files import inside_grid_of

_bulk = [0]


@contextmanager
def bulk_edit():
    """Inside it, property updates skip the refresh (the caller refreshes once at the end)."""
    _bulk[0] += 1
    try:
        yield
    finally:
        _bulk[0] -= 1


def in_bulk_edit() -> bool:
    return _bulk[0] > 0


def transfer_function_of(settings) -> TransferFunction | LabelTable:
    """The core TF described by an object's ``volviz`` settings (the one source of truth);
    a label map's is its LabelTable (each label's colour and visibility, Max Extinction)."""
    if settings.is_labels:
        return LabelTable(
            tuple((label.label_id, tuple(label.color), label.visible) for label in settings.labels),
            extinction=settings.max_extinction,
        )
    value_range = (settings.value_min, settings.value_max)
    sigma_max = settings.max_extinction
    if settings.use_bands and len(settings.bands):
        bands = [FeatureBand(b.centre, b.width, b.hue_scale, b.hue_shift, b.opacity) for b in settings.bands]
        return tfm.merge_bands(bands, value_range, sigma_max, log_scale=settings.log_scale)
    if not len(settings.color_points) or not len(settings.extinction_points):
        preset = settings.preset if settings.preset in tfm.PRESET_POINTS else defaults.PRESET
        preset += tfm.REVERSED if settings.preset_reversed else ""
        return tfm.preset(preset, value_range, sigma_max, settings.log_scale)
    colors = sorted((p.position, tuple(p.color)) for p in settings.color_points)
    extinction = sorted((p.position, p.extinction) for p in settings.extinction_points)
    return tfm.from_relative(value_range, colors, extinction, sigma_max, settings.log_scale)


def fill_points(settings, colors, relative_extinction) -> None:
    settings.color_points.clear()
    for u, rgb in colors:
        point = settings.color_points.add()
        point.position, point.color = u, rgb
    settings.extinction_points.clear()
    for u, r in relative_extinction:
        point = settings.extinction_points.add()
        point.position, point.extinction = u, r


def apply_preset(settings, name: str) -> None:
    """Fill the settings' points from a preset (``<preset>_r``: its colours reversed) and
    its value range, where it has one."""
    colors, extinction = tfm.preset_points(name)
    with bulk_edit():
        fill_points(settings, colors, extinction)
        settings.use_bands = False
        if tfm.preset_range(name):
            settings.value_min, settings.value_max = tfm.preset_range(name)


def apply_transfer_function(settings, tf: TransferFunction, preset: str = "custom") -> None:
    """Store a core TF in the settings (extinction relative to its maximum)."""
    sigma_max = tf.max_extinction if tf.max_extinction > 0 else 1.0
    with bulk_edit():
        settings.value_min, settings.value_max = tf.value_range
        settings.log_scale = tf.log_scale
        settings.max_extinction = sigma_max
        settings.use_bands = False
        fill_points(settings, tf.color_points, [(u, s / sigma_max) for u, s in tf.extinction_points])
        label_preset(settings, preset)


def label_preset(settings, preset: str = "custom") -> None:
    """Show ``preset`` (or Custom; ``<preset>_r`` as the preset, Reversed) in the panel
    without running the preset callbacks, which would overwrite the points."""
    names = list(tfm.PRESET_POINTS)
    reverse = preset not in names and preset.removesuffix(tfm.REVERSED) in names
    base = preset.removesuffix(tfm.REVERSED) if reverse else preset
    settings["preset"] = names.index(base) if base in names else len(names)  # Custom follows the presets
    settings["preset_reversed"] = reverse


def material_inputs(obj, settings=None) -> tuple | None:
    """What an object's material is built from: (field, TF, style, anisotropy, Clip or
    None), of the object's ``volviz`` settings or of ``settings`` (an evaluated copy's); None
    while they describe no valid TF."""
    from ...core.errors import VolVizError

    settings = settings or obj.volviz
    try:
        tf = transfer_function_of(settings)
        clip = clip_of(obj, settings, tf)
    except VolVizError:
        return None
    return settings.field_name, tf, settings.style, float(settings.anisotropy), clip


def clip_of(obj, settings=None, tf=None) -> Clip | None:
    """What the object's material cuts away (None: nothing), as the preview cuts it: the
    clip box in the box of the grid the frame shows (read from the VDB's metadata), the
    clip plane objects (by name: the material follows them as they move), and the bounds
    of what the preview draws where Cycles and EEVEE would draw beyond them (``Clip``):
    the box drawn where ``tf`` (the TF in use) gives the background 0 an extinction (Cycles
    would draw it around the grid's active voxels), else the data's box of a VDB whose ring of
    face copies holds anything (the same on every step of a series)."""
    from .vdb_files import read_vdb_box

    settings = settings or obj.volviz
    box = lo = hi = bounds = None
    path = volume_file_at(obj)
    if path is not None and path.is_file():  # outside a sequence's frames nothing shows
        boxes = read_vdb_box(path, settings.field_name or None)
        if settings.use_clip_box:
            box = _rows(boxes.drawn)
            lo, hi = tuple(float(v) for v in settings.clip_min), tuple(float(v) for v in settings.clip_max)
        if tf is not None and float(tf.classify(np.zeros(1))[1][0]) > 0:
            bounds = _rows(boxes.drawn)
        elif boxes.ring:
            bounds = _rows(boxes.data)
    names = tuple((plane.original or plane).name for plane in clip_plane_objects(settings))
    if box is None and bounds is None and not names:
        return None
    return Clip(box, lo, hi, names, bounds)


def _rows(matrix) -> tuple:
    return tuple(tuple(float(v) for v in row) for row in matrix)


def refresh_material(obj, inputs: tuple | None = None) -> TransferFunction | None:
    """Rebuild the object's material from its settings (or from ``material_inputs``); the
    TF used, or None when it is invalid."""
    inputs = inputs or material_inputs(obj)
    if inputs is None:
        return None  # e.g. Min >= Max while the user is typing: keep the last good material
    field_name, tf, style, anisotropy, clip = inputs
    if obj.data.materials and obj.data.materials[0] is not None:
        import bpy

        if isinstance(tf, LabelTable):
            update_label_material(obj.data.materials[0], field_name, tf, style, anisotropy, clip)
        else:
            inside = inside_grid_of(bpy.path.abspath(obj.data.filepath), field_name) if obj.data.filepath else None
            update_volume_material(obj.data.materials[0], field_name, tf, style, anisotropy, clip, inside)
    return tf


def create_volume_object(
    collection,
    vdb_path,
    grid_name: str,
    tf: TransferFunction,
    name: str,
    preset: str = "custom",
    style: str = defaults.STYLE,
    anisotropy: float = 0.0,
    statistics=None,
    source=None,
    label_ids=None,
    units: str = "",
    magnification: float = 1.0,
):
    """A Volume object reading ``vdb_path``, with a TF material; all or nothing.

    magnification : how many times larger than its file the volume is placed
    (``Volume.magnification``), kept on the object for its scale bar.

    label_ids : the IDs of a label map (the object shows them nearest-sampled, a colour each;
    its material reads their mask grids), or None for a scalar field.

    statistics : optional ``ValueStatistics`` shown in the panel.
    If any step fails, every datablock made so far is removed again, so the
    scene is left as it was.
    """
    import bpy

    made = []
    try:
        data = bpy.data.volumes.new(name)
        made.append((bpy.data.volumes, data))
        data.filepath = str(Path(vdb_path).resolve())
        # Blender's defaults would make Cycles treat voxels below an absolute 0.001 as empty
        # space (data in small units, 1e-6 kg/m^3, would vanish) and quantise the grid to half
        # floats. Every active voxel counts, at float32 as in the VDB and in Mitsuba's grids.
        data.render.clipping = 0.0
        data.render.precision = "FULL"
        inside = inside_grid_of(vdb_path, grid_name)  # an FE field with holes: interpolated within them
        material = build_volume_material(f"{name} TF", grid_name, tf, style, anisotropy, inside_grid=inside)
        if label_ids is not None:
            tf = LabelTable(tuple((k, palette_color(n), True) for n, k in enumerate(label_ids)))
            update_label_material(material, grid_name, tf, style, anisotropy)
        made.append((bpy.data.materials, material))
        data.materials.append(material)
        obj = bpy.data.objects.new(name, data)
        made.append((bpy.data.objects, obj))
        settings = obj.volviz
        with bulk_edit():
            settings.is_volume = True
            settings.field_name = grid_name
            settings.style = style
            settings.anisotropy = anisotropy
            if label_ids is not None:
                settings.is_labels = True
                settings.max_extinction = tf.extinction
                for label, rgb, _visible in tf.labels:
                    item = settings.labels.add()
                    item.label_id, item.name, item.color = label, f"Label {label}", rgb
            else:
                apply_transfer_function(settings, tf, preset)
            if source is not None:
                settings.source = str(source)
            settings.units = units
            settings.magnification = magnification
            if statistics is not None:
                settings.data_min, settings.data_max = statistics.minimum, statistics.maximum
                settings.histogram = statistics.sparkline()
                obj["volviz_histogram"] = list(statistics.fine_counts)
                obj["volviz_histogram_range"] = list(statistics.fine_range)
                settings.source_dtype = statistics.dtype
                settings.masked_voxels = statistics.masked_voxels
        if label_ids is None:
            made.append((bpy.data.node_groups, tf_widgets.ensure_editor(obj)))
        refresh_material(obj)  # with what the settings cut (the bounds of a VDB's ring: clip_of)
        collection.objects.link(obj)
        return obj
    except BaseException:
        for store, block in reversed(made):
            store.remove(block)
        raise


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


MAX_PLANE_OBJECTS = 6  # with the clip box's six, the preview's MAX_CLIP_PLANES
MAX_MORE_ISOSURFACES = 3  # with the threshold's, the preview's MAX_ISOSURFACES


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


def clip_plane_objects(settings) -> list:
    """The objects that cut the volume: the first clip plane (when on) and every enabled one
    of More Clip Planes, in order, at most MAX_PLANE_OBJECTS."""
    objects = [settings.clip_plane] if settings.use_clip_plane and settings.clip_plane is not None else []
    objects += [item.plane for item in settings.more_clip_planes if item.enabled and item.plane is not None]
    return objects[:MAX_PLANE_OBJECTS]


def attach_clip_plane(obj, plane_obj) -> bool:
    """Cut ``obj`` with ``plane_obj`` too: the first clip plane when it is free, else the next
    of More Clip Planes; False when the volume already has MAX_PLANE_OBJECTS."""
    settings = obj.volviz
    if settings.clip_plane is None or not settings.use_clip_plane:
        settings.clip_plane, settings.use_clip_plane = plane_obj, True
        return True
    if len(clip_plane_objects(settings)) >= MAX_PLANE_OBJECTS:
        return False
    item = settings.more_clip_planes.add()
    item.plane, item.enabled = plane_obj, True
    return True


def plane_empty(collection, plane, name: str = "Clip Plane"):
    """An Empty whose local XY plane is the world plane (nx, ny, nz, d) and whose +Z (its
    arrow) points to the side n.p + d > 0: at the plane's point nearest the origin."""
    import bpy
    import numpy as np
    from mathutils import Vector

    n = np.asarray(plane[:3], dtype=np.float64)
    length = float(np.linalg.norm(n))
    empty = bpy.data.objects.new(name, None)
    empty.empty_display_type = "SINGLE_ARROW"
    empty.location = tuple(-float(plane[3]) * n / length**2)
    empty.rotation_mode = "QUATERNION"
    empty.rotation_quaternion = Vector((0.0, 0.0, 1.0)).rotation_difference(Vector(tuple(n / length)))
    collection.objects.link(empty)
    return empty


def clip_planes_of(settings) -> tuple:
    """The world planes (nx, ny, nz, d), n.p + d >= 0 kept, of the clip plane objects: each
    one's local z >= 0, i.e. the third row of its world-to-local matrix (a degenerate,
    zero-scaled object cuts nothing)."""
    planes = (local_xy_plane(plane_obj) for plane_obj in clip_plane_objects(settings))
    return tuple(plane for plane in planes if plane is not None)


def local_xy_plane(plane_obj) -> tuple | None:
    """The world plane (nx, ny, nz, d) of an object's local XY plane, its +Z side where
    n.p + d > 0: the third row of its world-to-local matrix (None for a degenerate one)."""
    import numpy as np

    try:
        row = np.linalg.inv(np.array(plane_obj.matrix_world, dtype=np.float64))[2]
    except np.linalg.LinAlgError:
        return None  # scaled to zero
    return tuple(float(v) for v in row) if np.linalg.norm(row[:3]) > 0 else None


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


def _sequence_number(obj, frame: int | None) -> int | None:
    import bpy

    from ...core.time_series import sequence_frame

    data = obj.data
    if frame is None:
        frame = bpy.context.scene.frame_current
    return sequence_frame(frame, data.frame_start, data.frame_duration, data.frame_offset, data.sequence_mode)


def _numbered_file(path: Path, number: int) -> Path:
    stem = path.name[: -len(path.suffix)] if path.suffix else path.name
    digits = len(stem) - len(stem.rstrip("0123456789"))
    if digits == 0:
        return path
    return path.with_name(f"{stem[:-digits]}{number:0{digits}d}{path.suffix}")


def volume_file_at(obj, frame: int | None = None) -> Path | None:
    """The VDB file a VolViz Volume object shows at ``frame`` (default: the scene's):
    its file, or for a sequence the numbered file Blender picks (None outside a
    clipped sequence)."""
    import bpy

    path = Path(bpy.path.abspath(obj.data.filepath))
    if not obj.data.is_sequence:
        return path
    number = _sequence_number(obj, frame)
    return None if number is None else _numbered_file(path, number)


def box_corners(obj) -> np.ndarray:
    """(8, 3) world corners of a Volume object's box: for a VolViz volume the box its VDB is
    drawn over at the scene's frame (``vdb_files.read_vdb_box``, from the file's metadata),
    else Blender's bounding box (which rounds a grid out to OpenVDB's 8^3 leaves)."""
    from .vdb_files import read_vdb_box

    m = np.array(obj.matrix_world)
    path = volume_file_at(obj) if obj.volviz.is_volume and obj.data.filepath else None
    if path is not None and path.is_file():
        unit = read_vdb_box(path, obj.volviz.field_name or None).drawn
        cube = np.array([[x, y, z, 1.0] for x in (0, 1) for y in (0, 1) for z in (0, 1)])
        local = (cube @ np.asarray(unit).T)[:, :3]
    else:
        local = np.array([tuple(v) for v in obj.bound_box], dtype=np.float64)
    return local @ m[:3, :3].T + m[:3, 3]


def is_previewed(obj) -> bool:
    """A VolViz volume the GPU preview draws."""
    return obj.type == "VOLUME" and obj.volviz.is_volume and obj.volviz.show_preview


def sequence_stride(obj) -> int:
    """Frames per time step of a sequence baked with ``--stride`` (1 otherwise)."""
    return max(int(obj.get("volviz_stride", 1)), 1)


def steps_shown_at(obj, frame: int | None = None) -> tuple[list[Path], float]:
    """([file], 0) the preview draws at ``frame``; for a slow-motion sequence (baked with a
    stride K, ``volviz_stride``) that interpolates steps, between two baked steps
    ([step before, step after], w): it blends them, (1 - w) before + w after, the values
    the baked in-between file holds. ([], 0) outside a clipped sequence."""
    import bpy

    path = volume_file_at(obj, frame)
    if path is None:
        return [], 0.0
    stride = sequence_stride(obj)
    if not obj.data.is_sequence or stride <= 1 or not obj.volviz.interpolate_steps:
        return [path], 0.0
    number = _sequence_number(obj, frame)
    offset = (number - 1) % stride
    if offset == 0:
        return [path], 0.0
    base = Path(bpy.path.abspath(obj.data.filepath))
    before, after = _numbered_file(base, number - offset), _numbered_file(base, number - offset + stride)
    if not (before.is_file() and after.is_file()):
        return [path], 0.0  # the steps are not all there: the baked frame itself
    return [before, after], offset / stride


def remove_objects(objects) -> None:
    """Remove objects with their data (Volume or mesh) and materials: undoing a failed import."""
    import bpy

    for obj in reversed(list(objects)):
        data = obj.data
        materials = list(getattr(data, "materials", []))
        editor = obj.volviz.tf_editor
        bpy.data.objects.remove(obj)
        if editor is not None and editor.users == 0:
            bpy.data.node_groups.remove(editor)
        if isinstance(data, bpy.types.Volume):
            bpy.data.volumes.remove(data)
        elif isinstance(data, bpy.types.Mesh):
            bpy.data.meshes.remove(data)
        for material in materials:
            if material is not None:
                bpy.data.materials.remove(material)


def load_transfer_function_file(obj, path) -> TransferFunction:
    """Apply a TF JSON file to an object (its bands too, when the file has them)."""
    path = Path(path)
    tf = TransferFunction.from_json(path)
    data = json.loads(path.read_text())
    settings = obj.volviz
    with bulk_edit():
        apply_transfer_function(settings, tf)
        if data.get("bands"):
            settings.bands.clear()
            for spec in data["bands"]:
                band = settings.bands.add()
                for key in ("centre", "width", "hue_scale", "hue_shift", "opacity"):
                    setattr(band, key, float(spec[key]))
            settings.max_extinction = float(data.get("max_extinction", settings.max_extinction))
            settings.use_bands = True
    refresh_material(obj)  # the ramp and curve follow at the next reconcile (tf_editor)
    return tf
