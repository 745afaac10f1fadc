"""The library's verbs: one a job, the command line's options by the same names.

``read``, ``read_all``, ``from_array`` and ``tf`` run without Blender (an OpenVDB file
excepted: Blender's openvdb reads it). ``preview``, ``resample_sph``, ``resample_fe`` and
``bake`` run in the session (``api.session``), started by the first of them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core import defaults
from ..core.errors import OptionError
from ..core.transfer_function import TransferFunction
from ..core.volume import Volume, affine_from_voxel_size
from . import session
from .image import Image
from .reading import only_field, read_volumes, reader_options
from .resampled import Resampled


def read_all(path, *, labels=None, **options) -> list[Volume]:
    """Every field of a file VolViz reads (grids, DICOM series, NIfTI, TIFF stacks, OME-Zarr,
    MRC maps, VTK, HDF5, NumPy, raw with ``shape`` and ``dtype``, OpenVDB), placed in
    metres as an import places them. ``options``: the command line's reader options by their
    names (``format``, ``field``, ``voxel_size``, ``origin``, ``scale``, ``nonfinite``,
    ``time_step``, ``series_uid``, ``level``, ``shape``, ``dtype``, ``byte_order``,
    ``header_bytes``); ``labels``: read as label maps (True), not (False), as the file says
    (None)."""
    return read_volumes(path, labels=labels, **reader_options(**options))


def read(path, *, labels=None, **options) -> Volume:
    """The one field of a file (``read_all``'s options; ``field=`` picks one of several).
    A file of several fields (channels, arrays) without ``field`` is refused, naming them."""
    volumes = read_all(path, labels=labels, **options)
    return only_field(volumes, path, "read(path, field=NAME) reads one, read_all(path) all")


def from_array(
    array,
    *,
    voxel_size=1.0,
    origin=(0.0, 0.0, 0.0),
    affine=None,
    field: str = "density",
    units: str = "",
    labels: bool = False,
) -> Volume:
    """A Volume of a NumPy array indexed [i, j, k] = x, y, z (``np.asarray``'d to float32),
    placed by ``voxel_size`` (metres, one or three) and ``origin`` (the world position of
    voxel (0, 0, 0)), or by ``affine`` (4x4 index to world). NaN and Inf are refused, naming
    the first voxel."""
    data = np.asarray(array)
    if affine is None:
        affine = affine_from_voxel_size(voxel_size, origin)
    return Volume(
        data,
        np.asarray(affine, dtype=np.float64),
        field_name=field,
        units=units,
        labels=labels,
        source_dtype=str(data.dtype),
    )


def tf(preset: str = defaults.PRESET, *, range=None, volume=None, max_extinction=None, log_scale=False):
    """A transfer function: ``preset`` over ``range`` (min, max), or over ``volume``'s robust
    range with the extinction an import gives it (the default look); ``max_extinction``: per
    metre at the top of the range (default 10 with a range, the import's with a volume)."""
    from ..core.transfer_function import preset as preset_tf
    from ..core.transfer_function import preset_names, preset_range

    if preset not in preset_names():
        raise OptionError(f"unknown preset {preset!r} (known: {', '.join(preset_names())})", element="preset")
    if volume is not None and range is None:
        from ..core.volume_tf import default_transfer_function

        made = default_transfer_function(_volume_of(volume), preset, log_scale=log_scale)
        if max_extinction is None:
            return made
        return preset_tf(preset, made.value_range, float(max_extinction), log_scale)
    value_range = tuple(range) if range is not None else preset_range(preset) or (0.0, 1.0)
    return preset_tf(preset, value_range, 10.0 if max_extinction is None else float(max_extinction), log_scale)


def _volume_of(volume):
    if isinstance(volume, Resampled):
        return volume.volume
    if isinstance(volume, (str, Path)):
        return read(volume)
    if not isinstance(volume, Volume):
        raise OptionError(f"a volume is a volviz Volume, a resample's result or a path, got {type(volume).__name__}")
    return volume


def preview(
    volume,
    *,
    tf: TransferFunction | str | None = None,
    camera=None,
    width: int | None = None,
    height: int | None = None,
    eye=None,
    target=None,
    up=(0.0, 0.0, 1.0),
    view=None,
    fov: float | None = None,
    ortho: float | None = None,
    mode: str = "composite",
    samples_per_voxel: float = 2.0,
    iso: float | None = None,
    isosurfaces=(),
    jitter: bool = False,
    clip_planes=(),
    texture: str = "auto",
    shading=None,
    lights=None,
    legend: bool = False,
    scale_bar: bool = False,
    legend_title: str | None = None,
    legend_corner: str | None = None,
    stereo: float | None = None,
    grid: str | None = None,
) -> Image:
    """The GPU preview of ``volume`` (a Volume, a resample's result, or a file: an OpenVDB
    file as ``volviz preview`` draws it, any other read), as ``volviz preview`` renders it
    with the same options: ``tf`` (a TransferFunction or a preset name, default the
    import's), the view (``camera``: a ``Camera``; else framing the volume from ``view``,
    ``fov`` degrees wide, or ``eye``/``target``/``up``, ``ortho`` metres wide), ``mode``
    (composite, mip, average, iso, dvt, ...), the lighting (``shading=True`` or a ``Shading``;
    ``lights=True`` for the key light or a ``Lights``), clip planes (nx, ny, nz, d) each,
    the legends. An ``Image``: linear float RGBA (premultiplied), ``display()`` its sRGB."""
    from ..core.lighting import Lights, Shading
    from ..core.preview_settings import PreviewSettings
    from .preview import check_lighting, key_light, preview_camera, preview_legends

    if isinstance(volume, (str, Path)) and Path(volume).suffix.lower() == ".vdb":
        shown = session.call("api.preview", "read_for_preview", str(volume), grid)
    else:
        shown = _volume_of(volume)
    transfer = _transfer_function(tf, shown)
    if camera is None:
        camera = preview_camera(shown, width, height, eye=eye, target=target, up=up, view=view, fov=fov, ortho=ortho)
    shaded = Shading() if shading is True else (shading or None)
    lit = key_light(camera) if lights is True else (lights or None)
    if shaded is not None and not isinstance(shaded, Shading):
        raise OptionError("shading is True or a volviz Shading", element="shading")
    if lit is not None and not isinstance(lit, Lights):
        raise OptionError("lights is True or a volviz Lights", element="lights")
    check_lighting(mode, shaded is not None, lit is not None)
    settings = PreviewSettings(
        mode=mode,
        samples_per_voxel=samples_per_voxel,
        iso_value=iso if iso is not None else float(np.mean(transfer.value_range)),
        isosurfaces=tuple(tuple(s) for s in isosurfaces),
        jitter=jitter,
        clip_planes=tuple(tuple(float(v) for v in p) for p in clip_planes),
        shaded=shaded,
        lit=lit,
    )
    legends = preview_legends(shown, transfer, camera, legend, scale_bar, legend_title, legend_corner)
    result = session.call(
        "api.preview", "render_preview", shown, transfer, camera, settings, texture, legends, stereo, timed=False
    )
    info = {
        "engine": "preview",
        "mode": mode,
        "level": result.level,
        "texture": result.precision,
        "timings": result.timings,
        "camera": camera,
        "transfer_function": transfer,
        "notes": list(legends.notes),
    }
    return Image(result.image, info)


def _transfer_function(tf, volume):
    from ..core.volume_tf import default_transfer_function

    if tf is None:
        return default_transfer_function(volume, defaults.PRESET)
    if isinstance(tf, str):
        return default_transfer_function(volume, tf)
    return tf


def resample_sph(
    particles,
    *,
    fields=("density",),
    vectors=(),
    resolution: int | None = None,
    voxel_size=None,
    bounds=None,
    quality: str = "default",
    kernel: str | None = None,
    normalize: bool = False,
    min_weight: float | None = None,
    level_h: float | None = None,
    box_h: float | None = None,
    subsamples: int | None = None,
    backend: str = defaults.BACKEND,
    format: str | None = None,
    columns=None,
    part_type: int = 0,
    smoothing: str = "knn",
    neighbours: int | None = None,
) -> Resampled:
    """SPH particles (a file any particle reader takes, or ``Particles``) resampled to a grid
    of ``resolution`` voxels along its longest side (default 128) or of ``voxel_size``, over
    ``bounds`` ((x0, y0, z0), (x1, y1, z1); default every particle's support), as
    ``volviz resample-sph`` does with the same options (``quality`` preset and its knobs,
    ``backend`` gpu or cpu). ``vectors``: particle vector fields (``velocity``) kept as vectors,
    the mass-weighted mean per voxel, in ``.vectors[name]`` (a ``VectorVolume``; its magnitude
    among the volumes as ``NAME_magnitude``). A ``Resampled``: ``.volume``,
    ``.volumes[field]``, ``.vectors``, ``.report``."""
    from .resample import sph_settings, sph_source

    if isinstance(fields, str):
        fields = (fields,)
    if isinstance(vectors, str):
        vectors = (vectors,)
    source = sph_source(
        particles if not isinstance(particles, Path) else str(particles),
        format=format,
        columns=columns,
        part_type=part_type,
        smoothing=smoothing,
        neighbours=neighbours,
    )
    settings = sph_settings(
        quality,
        kernel=kernel,
        normalize=normalize,
        min_weight=min_weight,
        level_h=level_h,
        box_h=box_h,
        subsamples=subsamples,
    )
    return session.call(
        "api.resample",
        "resampled_particles",
        source,
        settings,
        fields=tuple(fields),
        vectors=tuple(vectors),
        resolution=resolution,
        voxel_size=voxel_size,
        bounds=bounds,
        backend=backend,
    )


def resample_fe(
    mesh,
    *,
    fields=None,
    vectors=(),
    resolution: int | None = None,
    voxel_size=None,
    bounds=None,
    backend: str = defaults.BACKEND,
    format: str | None = None,
    time_step: int | None = None,
) -> Resampled:
    """A finite-element mesh file (VTU, Exodus II, Gmsh, XDMF, Abaqus, ... through meshio)
    scan-converted to a grid, its fields (default the first) sampled with the cells' own
    interpolation, as ``volviz resample-fe`` does; ``vectors`` (point or cell vectors) kept as
    vectors, in ``.vectors[name]``. A ``Resampled``."""
    if isinstance(fields, str):
        fields = (fields,)
    if isinstance(vectors, str):
        vectors = (vectors,)
    return session.call(
        "api.resample",
        "resampled_mesh",
        str(mesh),
        fields=fields,
        vectors=tuple(vectors),
        resolution=resolution,
        voxel_size=voxel_size,
        bounds=bounds,
        backend=backend,
        format=format,
        time_step=time_step,
    )


def bake(series, out, **options) -> dict:
    """A series (a file with time steps, a file pattern, a .pvd) baked to ``out``, one VDB a
    step, as ``volviz bake`` does (``kind``, ``name``, ``fields``, ``resolution``,
    ``voxel_size``, ``bounds``, ``origin``, ``backend``, ``stride``, ``scheduler``,
    ``workers``). What was baked: the files, the steps converted and kept, their times."""
    result = session.call("api.baking", "bake", str(series), str(out), **options)
    return {
        "files": [Path(f) for f in result.files],
        "converted": list(result.converted),
        "cached": list(result.cached),
        "times": list(result.times),
        "timings": dict(result.timings),
    }
