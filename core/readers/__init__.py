"""Grid readers: files to Volumes, chosen by format name or file extension.

Every reader is ``read_x(path, *, placement, field_name, nonfinite, **format_options) -> list[Volume]``
(a file may hold several fields). Readers validate before allocating, never
let NaN/Inf through (refused, or masked when asked), and raise VolVizError
naming the file, the element and the reason. OpenVDB files are read in
``addon/bridge/vdb_read.py`` (the openvdb module lives inside Blender).
"""

from __future__ import annotations

import inspect
from pathlib import Path

from ..errors import ReadError, VolVizError, errors_of_kind, reading
from ..format_registry import FileFormat, FormatRegistry
from .dicom_series import read_dicom_series
from .image_stacks import SLICE_FORMATS, read_png_stack, read_tiff, slice_kind
from .input_checks import check_regular_file
from .mrc_maps import read_mrc
from .nibabel_images import FORMATS as NIBABEL_FORMATS
from .nibabel_images import read_nibabel
from .nrrd_files import read_nrrd
from .numpy_files import read_npy, read_npz
from .ome_zarr import image_folder, read_ome_zarr
from .placement import Placement
from .raw_files import read_raw
from .vtk_image import read_legacy_vtk, read_vti

# Grid formats by name (the import menu lists them in this order).
FORMATS = FormatRegistry("grid")
GridFormat = FileFormat


def register_format(fmt: GridFormat) -> None:
    FORMATS.register(fmt)


register_format(GridFormat("npy", "NumPy array", (".npy",), read_npy))
register_format(GridFormat("npz", "NumPy archive", (".npz",), read_npz))
register_format(GridFormat("nrrd", "NRRD", (".nrrd", ".nhdr"), read_nrrd))
register_format(GridFormat("raw", "Raw binary (shape and dtype given)", (".raw", ".bin"), read_raw))
register_format(GridFormat("vti", "VTK XML ImageData", (".vti",), read_vti))
register_format(GridFormat("vtk_image", "VTK legacy STRUCTURED_POINTS", (".vtk",), read_legacy_vtk))
for _name, (_label, _extensions, _) in NIBABEL_FORMATS.items():
    register_format(GridFormat(_name, _label, _extensions, read_nibabel))
register_format(GridFormat("tiff", "TIFF stack", (".tif", ".tiff"), read_tiff))
register_format(GridFormat("png_stack", "Numbered PNG slices", (".png",), read_png_stack))
register_format(GridFormat("dicom", "DICOM series", (".dcm",), read_dicom_series))
register_format(GridFormat("mrc", "MRC / CCP4 map", (".mrc", ".map", ".ccp4", ".mrcs"), read_mrc))
register_format(GridFormat("ome_zarr", "OME-Zarr image", (".zarr", ".ome.zarr"), read_ome_zarr))


def format_for(path, format_name: str | None = None) -> GridFormat:
    """The format named, or the one whose extension the file has (``FormatRegistry.for_path``);
    a folder holding DICOM files is a DICOM series, one holding 2D TIFF or PNG slices a stack of
    them (``image_stacks.slice_kind``: the kind most of its slices are), an OME-Zarr image's
    metadata file its folder's."""
    if format_name is None and Path(path).is_dir():
        if _holds_dicom(Path(path)):
            return FORMATS["dicom"]
        kind = slice_kind(path) if not Path(path).name.lower().endswith(".zarr") else None
        if kind is not None:
            return FORMATS[SLICE_FORMATS[kind]]
    return FORMATS.for_path(image_folder(path), format_name)


def _holds_dicom(folder: Path, looked_at: int = 16) -> bool:
    """Whether one of the first files of ``folder`` is DICOM: a .dcm name, or the DICM
    marker at byte 128 of a DICOM Part 10 file (series often come without extensions)."""
    for count, entry in enumerate(sorted(folder.iterdir())):
        if count >= looked_at:
            break
        if not entry.is_file():
            continue
        if entry.suffix.lower() == ".dcm":
            return True
        try:
            with open(entry, "rb") as handle:
                handle.seek(128)
                if handle.read(4) == b"DICM":
                    return True
        except OSError:
            continue
    return False


@errors_of_kind(ReadError)
def read_grid(
    path,
    *,
    format_name: str | None = None,
    voxel_size=None,
    origin=None,
    field_name=None,
    nonfinite: str = "refuse",
    scale: float | None = None,
    **format_options,
) -> list:
    """Read any supported grid file as a list of Volumes, placed in metres (``Placement``:
    ``scale`` metres per file length unit, default from the unit the file states)."""
    check_regular_file(path)
    fmt = format_for(path, format_name)
    placement = Placement(voxel_size=voxel_size, origin=origin, scale=scale)
    accepted = inspect.signature(fmt.read).parameters
    if "time_step" in format_options and "time_step" not in accepted:
        raise VolVizError(
            f"{fmt.label} files hold one time step: a time step is for 4D files (NIfTI, MGH, PAR/REC, TIFF "
            "hyperstacks, OME-Zarr)",
            path=path,
            element="time step",
        )
    refuse_unused_options(fmt.label, [name for name in format_options if name not in accepted], path)
    with reading(path, f"{fmt.label} file"):
        return fmt.read(Path(path), placement=placement, field_name=field_name, nonfinite=nonfinite, **format_options)


def refuse_unused_options(label: str, names, path) -> None:
    """Refuse the format options ``names`` (keywords) a format of ``label`` would not use,
    naming them as the command line spells them: never silently dropped."""
    if names:
        options = ", ".join("--" + name.replace("_", "-") for name in names)
        raise VolVizError(f"{label} files take no {options}", path=path, element="options")


def grid_time_steps(path, format_name: str | None = None) -> int:
    """How many time steps a grid file holds (a 4D NIfTI/MGH/PAR-REC image's fourth axis, a
    TIFF hyperstack's or an OME-Zarr image's T axis; 1 for every other file), from its header alone."""
    path = Path(path)
    if not path.exists():
        return 1
    try:
        fmt = format_for(path, format_name)
    except VolVizError:
        return 1
    if fmt.read is read_ome_zarr:
        from .ome_zarr import time_steps_of

        return time_steps_of(path)
    if not path.is_file():
        return 1
    if fmt.read is read_nibabel:
        from .nibabel_images import time_steps_of

        return time_steps_of(path)
    if fmt.read is read_tiff:
        from .image_stacks import tiff_time_steps

        return tiff_time_steps(path)
    return 1
