"""The fuzz harness: valid seed files of every format the readers accept, written
with each format's own library (or shipped by it), mutated, each case read by VolViz's readers
in a child process with a memory limit and a timeout.

Mutations of each seed's file (its ``target``: for a set of files, the one mutated):

* truncation at every byte of its header (every byte of the first HEADER_EVERY_BYTE, then
  every line start of a text header and every HEADER_STRIDE-th byte) and at every structure
  boundary after it (and one byte either side): TIFF pages and strips, DICOM elements, zip
  members, HDF5 and netCDF datasets, PNG chunks, VTK XML tags and appended blocks, PLY
  elements, OpenVDB descriptors and grids, text lines, a file's last byte;
* header fields set to NaN, Inf, 0, negative, fractional and huge: through the format's own
  structure where the library describes it (nibabel's and mrcfile's header dtypes, tifffile's
  tag offsets, pydicom's elements, OpenVDB's descriptors as ``vdb_header`` reads them), the
  seed's dimensions and counts found as integers in a binary header, the numbers of a text
  header's fields (NRRD, VTK, PLY, OME-Zarr, XDMF, AFNI, PAR);
* VTK XML attributes that crashed VTK, bytes flipped, garbage appended, an empty file, a
  directory with the file's name.

Outcomes: ``clean`` (read, every value finite) and ``refused`` (a ``VolVizError``) are fine;
``traceback`` (any other exception), ``memory`` (the read hit the memory limit), ``crash``
(the process died), ``hang`` (past the timeout), ``nonfinite`` (NaN or Inf read as data) and
``lied`` are failures. ``lied``: a case whose mutation cannot make other data read clean as
other data than the seed's (a truncation, a NaN or Inf in the header: the same data or a
refusal; a count, a size or a placement field changed: the same values, or a refusal). The
seed itself is read first and must be clean; every case is compared with it by digest.

``tests/core/test_fuzz.py`` runs a bounded sample in the suite; ``scripts/fuzz.py`` runs every
deterministic case and as many byte flips as asked, and prints counts per format and outcome.
"""

from __future__ import annotations

import gzip
import json
import os
import random
import re
import select
import shutil
import struct
import subprocess
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
WORKER = HERE / "fuzz_worker.py"
SHAPE = (6, 5, 4)
MEMORY_LIMIT = 3 << 30  # bytes of address space per worker: a 1200^3 float64 read cannot fit
TIMEOUT_S = 20.0
BAD = ("traceback", "memory", "crash", "hang", "nonfinite", "lied")
AS_WRITTEN = "as written"
HEADER_EVERY_BYTE = 2048  # a header's bytes cut one by one up to here
HEADER_STRIDE = 32  # beyond it, every this many bytes (and every line start of a text header)
MAX_BOUNDARIES = 96  # structure boundaries cut around, spread over the file where there are more
# Header field values: (label, value for a float field, value for an integer field, oracle).
FIELD_VALUES = (
    ("NaN", float("nan"), None, "same"),
    ("Inf", float("inf"), None, "same"),
    ("-Inf", float("-inf"), None, "same"),
    ("0", 0.0, 0, "same-values"),
    ("negative", -2.5, -3, "same-values"),
    ("fractional", 0.37, None, "same-values"),
    ("huge", 1e30, 1 << 40, "same-values"),
)
TEXT_VALUES = (
    ("NaN", "nan", "same"),
    ("Inf", "inf", "same"),
    ("0", "0", "same-values"),
    ("negative", "-3", "same-values"),
    ("fractional", "{x}.5", "same-values"),
    ("huge", "1e30", "same-values"),
    ("huge integer", "99999999999", "same-values"),
)


@dataclass(frozen=True)
class Case:
    fmt: str  # seed name
    kind: str  # grid, particles, fe, vdb
    mutation: str
    path: str  # the file (or folder) handed to the reader
    options: str = "{}"  # the reader's options, as JSON (a raw file's shape and dtype)
    oracle: str = "any"  # any, same (as the seed reads), same-values (its values; placement may differ)


@dataclass(frozen=True)
class Seed:
    """A valid file (or set of files) in a folder of its own."""

    name: str
    kind: str
    folder: Path
    read: str  # handed to the reader, relative to folder ("." for the folder itself)
    target: str  # the file mutated, relative to folder
    options: dict = field(default_factory=dict)
    truncation_oracle: str = "same"  # "any" for formats that declare no length (text tables)
    binary_numbers: tuple = ()  # (value, numpy types) found in a binary header and poked
    text_fields: str | None = None  # a regex of the header lines (or attributes) whose numbers are poked
    nan_defined: str | None = None  # a regex of the fields whose NaN the format defines (NRRD: an unknown spacing)
    valid_cuts: bytes | None = None  # a regex whose matches end where a cut leaves a valid shorter file
    header_end: int | None = None  # where its header ends, when the writer knows


# -- seeds ---------------------------------------------------------------------------------------


def _grid() -> np.ndarray:
    return (np.arange(np.prod(SHAPE), dtype=np.float32).reshape(SHAPE) / 10.0 + 0.5).astype(np.float32)


DIMS = tuple((n, ("<i4", "<i2", "<i8", ">i4", ">i2", "<u2", ">u2")) for n in SHAPE)
SPACINGS = ((0.5, ("<f4", "<f8", ">f4", ">f8")), (1.5, ("<f4", "<f8", ">f4", ">f8")))
VTK_XML_FIELDS = r'(?:WholeExtent|Extent|Origin|Spacing|Direction|NumberOf\w+|offset|RangeMin|RangeMax)="[^"]*"'


def seeds(folder: Path, only=None) -> list[Seed]:
    """Every seed (or the ``only`` ones), each written by its format's own library (or shipped by
    it) in a folder of its own."""
    folder.mkdir(parents=True, exist_ok=True)
    out: list[Seed] = []

    def seed(name, kind, write, read=None, target=None, **extra):
        if only and name not in only:
            return
        home = folder / re.sub(r"[^\w.-]", "_", name)
        home.mkdir(parents=True, exist_ok=True)
        written = write(home)
        if written is None:
            shutil.rmtree(home, ignore_errors=True)
            return
        read = read or written
        out.append(Seed(name, kind, home, read, target or read, **extra))

    _grid_seeds(seed)
    _particle_seeds(seed)
    _mesh_seeds(seed)
    seed("vdb", "vdb", _write_vdb)
    return out


def seed_files(folder: Path, only=None) -> dict:
    """{seed name: (kind, path handed to the reader)} of the valid seeds (or the ``only`` ones)."""
    return {s.name: (s.kind, s.folder / s.read) for s in seeds(folder, only)}


def _nibabel_data(name: str) -> Path:
    import nibabel

    return Path(nibabel.__file__).parent / "tests" / "data" / name


def _grid_seeds(seed) -> None:
    import mrcfile
    import nibabel
    import nrrd
    import tifffile

    grid = _grid()
    stack = np.ascontiguousarray(grid.transpose(2, 1, 0))

    def saved(name, write):
        def run(home):
            write(home / name)
            return name

        return run

    seed("npy", "grid", saved("grid.npy", lambda p: np.save(p, grid)), binary_numbers=DIMS)
    seed("npz", "grid", saved("grid.npz", lambda p: np.savez_compressed(p, density=grid)))
    nifti = nibabel.Nifti1Image(grid, np.diag([0.5, 0.5, 0.5, 1.0]))
    seed("nii", "grid", saved("grid.nii", lambda p: nibabel.save(nifti, p)), header_end=352)
    seed("nii.gz", "grid", saved("grid.nii.gz", lambda p: nibabel.save(nibabel.Nifti1Image(grid, np.eye(4)), p)))
    seed("nii2", "grid", saved("grid.nii", lambda p: nibabel.save(nibabel.Nifti2Image(grid, np.eye(4)), p)))

    def members(home):  # two gzip members, as bgzip writes them
        nibabel.save(nifti, home / "single.nii")
        single = (home / "single.nii").read_bytes()
        (home / "single.nii").unlink()
        (home / "members.nii.gz").write_bytes(gzip.compress(single[:400]) + gzip.compress(single[400:]))
        return "members.nii.gz"

    seed("nii.bgz", "grid", members)

    def analyze(home):
        nibabel.save(nibabel.AnalyzeImage(grid, np.diag([0.5, 0.5, 0.5, 1.0])), home / "pair.hdr")
        return "pair.hdr"

    seed("analyze.hdr", "grid", analyze)
    seed("analyze.img", "grid", analyze, target="pair.img", header_end=0)
    mgh = nibabel.MGHImage(grid, np.diag([0.5, 0.5, 0.5, 1.0]))
    seed("mgz", "grid", saved("grid.mgz", lambda p: nibabel.save(mgh, p)))
    seed("mgh", "grid", saved("grid.mgh", lambda p: nibabel.save(mgh, p)), header_end=284)
    nrrd_fields = r"^(?:sizes|dimension|space directions|space origin|spacings|byte skip|line skip):.*$"
    header = {"encoding": "raw", "spacings": [0.5, 0.5, 0.5]}
    write = saved("raw.nrrd", lambda p: nrrd.write(str(p), grid, header))
    seed("nrrd", "grid", write, text_fields=nrrd_fields, nan_defined=r"^spacings:")
    seed("nrrd.gz", "grid", saved("gz.nrrd", lambda p: nrrd.write(str(p), grid, {"encoding": "gzip"})))

    def detached(home):
        nrrd.write(str(home / "detached.nhdr"), grid, {"encoding": "raw"}, detached_header=True)
        return "detached.nhdr"

    seed("nhdr", "grid", detached, text_fields=nrrd_fields, nan_defined=r"^spacings:")
    seed("nhdr.raw", "grid", detached, target="detached.raw", header_end=0)
    raw = {"shape": list(SHAPE), "dtype": "float32"}
    seed("raw", "grid", saved("grid.raw", lambda p: grid.ravel(order="F").tofile(p)), options=raw, header_end=0)
    imagej = saved("stack.tif", lambda p: tifffile.imwrite(p, stack, imagej=True, metadata={"axes": "ZYX"}))
    seed("tiff", "grid", imagej)
    for compression in ("zlib", "lzw"):
        write = saved(
            f"{compression}.tif",
            lambda p, c=compression: tifffile.imwrite(p, stack, compression=c, photometric="minisblack"),
        )
        seed(f"tiff.{compression}", "grid", write)
    ome = saved("stack.ome.tif", lambda p: tifffile.imwrite(p, stack, ome=True, metadata={"axes": "ZYX"}))
    seed("ome.tiff", "grid", ome)

    def mrc(home):
        with mrcfile.new(home / "map.mrc", overwrite=True) as handle:
            handle.set_data(stack)
            handle.voxel_size = 1.5
        return "map.mrc"

    seed("mrc", "grid", mrc, header_end=1024)
    _dicom_seeds(seed)
    _vtk_image_seeds(seed, grid)
    _png_seed(seed, grid)
    _ome_zarr_seeds(seed, grid)

    def shipped(*names):
        def run(home):
            for name in names:
                shutil.copy(_nibabel_data(name), home / name)
            return names[0]

        return run

    seed("minc2", "grid", shipped("minc2_1_scale.mnc"))
    seed("minc1", "grid", shipped("minc1_1_scale.mnc"))
    par_fields = (
        r"^\.\s+(?:Max\. number of|Image pixel size|Recon resolution|Scan resolution|FOV|Angulation|Off Centre).*$"
    )
    parrec = shipped("phantom_EPI_asc_CLEAR_2_1.PAR", "phantom_EPI_asc_CLEAR_2_1.REC")
    seed("parrec.PAR", "grid", parrec, text_fields=par_fields)
    seed("parrec.REC", "grid", parrec, target="phantom_EPI_asc_CLEAR_2_1.REC", header_end=0)
    afni_fields = r"name\s*=\s*(?:DATASET_DIMENSIONS|DELTA|ORIGIN|DATASET_RANK)\s+count\s*=\s*\d+\s+[^\n]*"
    afni = shipped("scaled+tlrc.HEAD", "scaled+tlrc.BRIK")
    seed("afni.HEAD", "grid", afni, text_fields=afni_fields)
    seed("afni.BRIK", "grid", afni, target="scaled+tlrc.BRIK", header_end=0)


def _dicom_seeds(seed) -> None:
    """pydicom's own CT_small.dcm alone in a folder (a .dcm is read with its series), a series
    of three MR slices made of MR_small.dcm, and the multi-frame RT dose rtdose.dcm."""
    import pydicom
    from pydicom.data import get_testdata_file
    from pydicom.uid import generate_uid

    def copied(name, as_name):
        def run(home):
            shutil.copy(get_testdata_file(name), home / as_name)
            return as_name

        return run

    seed("dcm", "grid", copied("CT_small.dcm", "ct.dcm"))

    def series(home):
        uid = generate_uid()
        for k in range(3):
            dataset = pydicom.dcmread(get_testdata_file("MR_small.dcm"))
            dataset.SeriesInstanceUID = uid
            dataset.SOPInstanceUID = generate_uid()
            dataset.file_meta.MediaStorageSOPInstanceUID = dataset.SOPInstanceUID
            dataset.ImagePositionPatient = [0.0, 0.0, 2.0 * k]
            dataset.save_as(home / f"mr{k}.dcm")
        return "mr0.dcm"

    seed("dcm.series", "grid", series, target="mr1.dcm")
    seed("dcm.multiframe", "grid", copied("rtdose.dcm", "dose.dcm"))


def _vtk_image_seeds(seed, grid: np.ndarray) -> None:
    try:
        import vtk
        from vtk.util import numpy_support
    except ImportError:  # VTK is optional in the extension
        return
    image = vtk.vtkImageData()
    image.SetDimensions(*grid.shape)
    image.SetSpacing(0.5, 0.5, 0.5)
    array = numpy_support.numpy_to_vtk(np.ascontiguousarray(grid.ravel(order="F")), deep=True)
    array.SetName("density")
    image.GetPointData().SetScalars(array)

    def written(name, writer, configure=None):
        def run(home):
            writer.SetFileName(str(home / name))
            writer.SetInputData(image)
            if configure:
                configure(writer)
            writer.Write()
            return name

        return run

    seed("vti", "grid", written("image.vti", vtk.vtkXMLImageDataWriter()), text_fields=VTK_XML_FIELDS)
    seed(
        "vti.raw",
        "grid",
        written(
            "raw.vti", vtk.vtkXMLImageDataWriter(), lambda w: (w.EncodeAppendedDataOff(), w.SetCompressorTypeToNone())
        ),
        text_fields=VTK_XML_FIELDS,
    )
    seed(
        "vti.ascii",
        "grid",
        written("ascii.vti", vtk.vtkXMLImageDataWriter(), lambda w: w.SetDataModeToAscii()),
        text_fields=VTK_XML_FIELDS,
    )
    legacy_fields = r"^(?:DIMENSIONS|SPACING|ORIGIN|POINT_DATA|CELL_DATA|SCALARS).*$"
    seed(
        "vtk",
        "grid",
        written("legacy.vtk", vtk.vtkStructuredPointsWriter(), lambda w: w.SetFileTypeToBinary()),
        text_fields=legacy_fields,
    )
    # Particles as VTK PolyData: points, a mass and a smoothing length per point.
    rng = np.random.default_rng(3)
    points = vtk.vtkPoints()
    points.SetData(numpy_support.numpy_to_vtk(rng.random((50, 3)), deep=True))
    poly = vtk.vtkPolyData()
    poly.SetPoints(points)
    for name, values in (("mass", np.full(50, 0.02)), ("h", np.full(50, 0.1))):
        values = numpy_support.numpy_to_vtk(values, deep=True)
        values.SetName(name)
        poly.GetPointData().AddArray(values)

    def vtp(name, configure=None):
        def run(home):
            writer = vtk.vtkXMLPolyDataWriter()
            writer.SetFileName(str(home / name))
            writer.SetInputData(poly)
            if configure:
                configure(writer)
            writer.Write()
            return name

        return run

    seed("vtp", "particles", vtp("points.vtp"), text_fields=VTK_XML_FIELDS)
    seed("vtp.binary", "particles", vtp("binary.vtp", lambda w: w.SetDataModeToBinary()), text_fields=VTK_XML_FIELDS)


def _png_seed(seed, grid: np.ndarray) -> None:
    from PIL import Image

    def run(home):
        slices = (grid / grid.max() * 250).astype(np.uint8)
        for k in range(slices.shape[2]):
            Image.fromarray(np.ascontiguousarray(slices[:, :, k].T)).save(home / f"slice_{k:03d}.png")
        return "slice_000.png"

    seed("png", "grid", run, target="slice_001.png")


def _ome_zarr_seeds(seed, grid: np.ndarray) -> None:
    import zarr

    zyx = np.ascontiguousarray(grid.transpose(2, 1, 0))
    axes = [{"name": n, "type": "space", "unit": "micrometer"} for n in "zyx"]
    dataset = {"path": "0", "coordinateTransformations": [{"type": "scale", "scale": [1.0, 0.5, 0.5]}]}

    def v2(home):
        root = zarr.open_group(str(home / "image.zarr"), mode="w", zarr_format=2)
        root.create_array("0", shape=zyx.shape, chunks=(2, 5, 6), dtype=zyx.dtype)[:] = zyx
        root.attrs["multiscales"] = [{"version": "0.4", "axes": axes, "datasets": [dataset]}]
        return "image.zarr"

    def v3(home):
        root = zarr.open_group(str(home / "image.zarr"), mode="w", zarr_format=3)
        root.create_array("0", shape=zyx.shape, chunks=(2, 5, 6), dtype=zyx.dtype)[:] = zyx
        root.attrs["ome"] = {"version": "0.5", "multiscales": [{"axes": axes, "datasets": [dataset]}]}
        return "image.zarr"

    zarr_fields = (
        r'"(?:shape|chunks|chunk_shape|scale|translation|fill_value|zarr_format|version)"\s*:\s*[^,}\]]*(?:\[[^\]]*\])?'
    )
    seed("ome_zarr.attrs", "grid", v2, target="image.zarr/.zattrs", text_fields=zarr_fields)
    seed("ome_zarr.zarray", "grid", v2, target="image.zarr/0/.zarray", text_fields=zarr_fields)
    seed("ome_zarr.chunk", "grid", v2, target="image.zarr/0/1.0.0", header_end=0)
    seed("ome_zarr.v3", "grid", v3, target="image.zarr/zarr.json", text_fields=zarr_fields)
    seed("ome_zarr.v3.array", "grid", v3, target="image.zarr/0/zarr.json", text_fields=zarr_fields)


def _particle_seeds(seed) -> None:
    import h5py
    import meshio

    n = 40
    rng = np.random.default_rng(7)
    xyz = rng.random((n, 3))
    table = np.column_stack([xyz, np.full(n, 0.1), np.full(n, 0.01)])

    def csv(home):
        np.savetxt(home / "particles.csv", table, delimiter=",", header="x,y,z,h,m", comments="")
        return "particles.csv"

    seed("csv", "particles", csv, truncation_oracle="any")

    def npz(home):
        np.savez(home / "particles.npz", x=xyz[:, 0], y=xyz[:, 1], z=xyz[:, 2], h=table[:, 3], m=table[:, 4])
        return "particles.npz"

    seed("particles.npz", "particles", npz)
    counts = ((n, ("<i4", "<i8", "<u4", ">i4")),)

    def hdf5(home):
        with h5py.File(home / "snap.hdf5", "w") as f:
            header = f.create_group("Header")
            header.attrs["NumPart_ThisFile"] = np.array([n, 0, 0, 0, 0, 0])
            header.attrs["MassTable"] = np.zeros(6)
            header.attrs["BoxSize"] = 1.0
            gas = f.create_group("PartType0")
            gas["Coordinates"] = xyz
            gas["SmoothingLength"] = table[:, 3]
            gas["Masses"] = table[:, 4]
            gas["Density"] = np.ones(n)
        return "snap.hdf5"

    seed("hdf5", "particles", hdf5, binary_numbers=counts)
    cloud = meshio.Mesh(xyz, [("vertex", np.arange(n)[:, None])], point_data={"h": table[:, 3], "m": table[:, 4]})
    faces = meshio.Mesh(xyz, [("triangle", np.array([[0, 1, 2], [2, 3, 4], [4, 5, 6]]))], point_data={"h": table[:, 3]})
    ply_fields = r"^(?:element|format).*$"

    def meshio_file(name, mesh, **options):
        def run(home):
            mesh.write(home / name, **options)
            return name

        return run

    seed("ply", "particles", meshio_file("particles.ply", cloud, binary=True), text_fields=ply_fields)
    seed("ply.faces", "particles", meshio_file("faces.ply", faces, binary=True), text_fields=ply_fields)
    seed("ply.ascii", "particles", meshio_file("ascii.ply", faces, binary=False), text_fields=ply_fields)
    seed(
        "particles.vtu",
        "particles",
        meshio_file("points.vtu", cloud, binary=True),
        text_fields=VTK_XML_FIELDS,
    )
    # Legacy VTK declares its sections by keyword lines alone: a file cut between them is a
    # shorter valid file, so a truncation may read as other data (as a CSV's may).
    seed("particles.vtk", "particles", meshio_file("points.vtk", cloud, binary=True), truncation_oracle="any")


def _mesh_seeds(seed) -> None:
    import meshio

    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=np.float64)
    cells = [("tetra", np.array([[0, 1, 2, 3], [1, 2, 3, 4]]))]
    mesh = meshio.Mesh(
        points,
        cells,
        point_data={"temperature": np.arange(5, dtype=np.float64)},
        cell_data={"p": [np.array([1.0, 2.0])]},
    )

    def meshio_file(name, **options):
        def run(home):
            mesh.write(home / name, **options)
            return name

        return run

    seed("vtu", "fe", meshio_file("mesh.vtu", binary=False), text_fields=VTK_XML_FIELDS)
    seed("vtu.binary", "fe", meshio_file("binary.vtu", binary=True), text_fields=VTK_XML_FIELDS)
    # A Gmsh file cut right after a section's $End line is a valid file of the sections before.
    seed("msh", "fe", meshio_file("mesh.msh", file_format="gmsh", binary=True), valid_cuts=rb"\$End\w+\n?")
    seed("fe.vtk", "fe", meshio_file("mesh.vtk", binary=True), truncation_oracle="any")
    seed("inp", "fe", meshio_file("mesh.inp", file_format="abaqus"), truncation_oracle="any")
    seed("bdf", "fe", meshio_file("mesh.bdf", file_format="nastran"), truncation_oracle="any")
    xdmf_fields = r'(?:Dimensions|NumberOfElements|NodesPerElement|Precision)="[^"]*"'
    seed("xdmf", "fe", meshio_file("mesh.xdmf"), text_fields=xdmf_fields)
    seed("xdmf.h5", "fe", meshio_file("mesh.xdmf"), target="mesh.h5")
    from exodus_files import write_exodus

    tetra = [("TETRA", np.array([[0, 1, 2, 3], [1, 2, 3, 4]]))]
    nodal = {"temperature": np.arange(5.0)[None]}
    for name, fmt in (("exodus", "NETCDF3_CLASSIC"), ("exodus.nc4", "NETCDF4")):

        def exodus(home, fmt=fmt):
            write_exodus(home / "mesh.exo", points, tetra, [0.0], nodal=nodal, fmt=fmt)
            return "mesh.exo"

        counts = ((5, (">i4", "<i4", "<i8")), (2, (">i4", "<i4", "<i8")), (4, (">i4", "<i4", "<i8")))
        seed(name, "fe", exodus, binary_numbers=counts)


VDB_WRITER = """
import sys
import bpy
import numpy as np
bpy.utils.expose_bundled_modules()
import openvdb
density = openvdb.FloatGrid()
density.copyFromArray((np.arange(120, dtype=np.float32).reshape(6, 5, 4) / 10 + 0.5))
density.name = "density"
density.transform = openvdb.createLinearTransform(0.5)
temperature = openvdb.FloatGrid()
temperature.copyFromArray(np.full((3, 3, 3), 300.0, np.float32))
temperature.name = "temperature"
openvdb.write(sys.argv[1], grids=[density, temperature], metadata={"creator": "fuzz"})
"""


def bpy_importable() -> bool:
    import importlib.util

    return importlib.util.find_spec("bpy") is not None


def _write_vdb(home: Path) -> str | None:
    """A two-grid VDB written by Blender's own openvdb, in a child process (bpy must not be
    imported into the caller: the ``addon`` fixture sets up its own Blender); None without bpy."""
    if not bpy_importable():
        return None
    env = dict(os.environ, HOME=str(home / "blender-home"))
    done = subprocess.run(
        [sys.executable, "-c", VDB_WRITER, str(home / "grids.vdb")],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    shutil.rmtree(home / "blender-home", ignore_errors=True)
    if done.returncode != 0 or not (home / "grids.vdb").is_file():
        raise RuntimeError(f"the VDB seed was not written: {done.stderr[-2000:]}")
    return "grids.vdb"


# -- structure -----------------------------------------------------------------------------------


def _text_like(data: bytes) -> bool:
    head = data[:4096]
    return bool(head) and sum(32 <= b < 127 or b in (9, 10, 13) for b in head) > 0.95 * len(head)


def structure(seed: Seed, data: bytes) -> tuple[int, list[int]]:
    """(where the target's header ends, the structure boundaries after it), from the format's
    own library where it describes them, else from the file's text or magic."""
    path = seed.folder / seed.target
    size = len(data)
    header, bounds = None, []
    try:
        header, bounds = _structure(seed, path, data)
    except Exception:  # noqa: BLE001  (a seed the describing library cannot take: the fallback)
        header, bounds = None, []
    if seed.header_end is not None:
        header = seed.header_end
    if header is None:
        header = min(size, 512)
    if _text_like(data):  # every line start of a text file
        bounds += [m.end() for m in re.finditer(rb"\n", data)]
    bounds += [size * k // 32 for k in range(1, 32)] + [size - 1]
    bounds = sorted({b for b in bounds if header < b < size})
    if len(bounds) > MAX_BOUNDARIES:
        pick = np.linspace(0, len(bounds) - 1, MAX_BOUNDARIES).round().astype(int)
        bounds = [bounds[k] for k in sorted(set(pick))]
    return min(header, size), bounds


def _structure(seed: Seed, path: Path, data: bytes):
    name = path.name.lower()
    if data.startswith(b"\x93NUMPY"):
        length = struct.unpack("<H", data[8:10])[0] if data[6] == 1 else struct.unpack("<I", data[8:12])[0]
        return 10 + length if data[6] == 1 else 12 + length, []
    if data.startswith(b"PK\x03\x04"):
        import zipfile

        with zipfile.ZipFile(path) as archive:
            starts = [info.header_offset for info in archive.infolist()]
            ends = [info.header_offset + 30 + len(info.filename) + info.compress_size for info in archive.infolist()]
        central = data.rfind(b"PK\x01\x02", 0)
        return 30 + len(archive.infolist()[0].filename), starts + ends + [data.find(b"PK\x01\x02"), central]
    if data[128:132] == b"DICM" or name.endswith(".dcm"):
        import pydicom

        dataset = pydicom.dcmread(path)
        bounds = []
        for tag in list(dataset.keys()):
            raw = dataset.get_item(tag)
            tell = getattr(raw, "value_tell", None)
            if tell is not None:
                bounds += [tell - 8, tell, tell + (getattr(raw, "length", 0) or 0)]
        pixel = dataset.get_item("PixelData") if "PixelData" in dataset else None
        return getattr(pixel, "value_tell", None), bounds
    if data[:4] in (b"II*\x00", b"MM\x00*"):
        import tifffile

        bounds = []
        with tifffile.TiffFile(path) as tif:
            for page in tif.pages:
                bounds.append(page.offset)
                bounds += [int(o) for o in page.dataoffsets] + [
                    int(o + c) for o, c in zip(page.dataoffsets, page.databytecounts, strict=True)
                ]
        return min(bounds[1:] or [8]), bounds
    if data.startswith(b"\x89HDF"):
        import h5py

        bounds = []
        with h5py.File(path, "r") as handle:

            def visit(_, item):
                if isinstance(item, h5py.Dataset) and item.id.get_offset() is not None:
                    bounds.extend([item.id.get_offset(), item.id.get_offset() + item.id.get_storage_size()])

            handle.visititems(visit)
        return min(bounds or [512]), bounds
    if data[:3] == b"CDF":
        from scipy.io import netcdf_file

        bounds = []
        with netcdf_file(path, "r", mmap=False) as handle:
            for variable in handle.variables.values():
                stored = np.ascontiguousarray(variable.data).astype(variable.data.dtype.newbyteorder(">")).tobytes()
                at = data.find(stored) if stored else -1
                if at > 0:
                    bounds += [at, at + len(stored)]
        return min(bounds or [512]), bounds
    if data.startswith(b"\x89PNG"):
        bounds, at = [], 8
        while at + 8 <= len(data):
            bounds.append(at)
            at += 12 + struct.unpack(">I", data[at : at + 4])[0]
        return 33, bounds
    if data.startswith(b"ply"):
        load_volviz()
        from volviz.core.particle_readers.ply_header import read_ply_header

        header = read_ply_header(path)
        return header.data_start, []
    if data.startswith(b"\x20BDV"):
        load_volviz()
        from volviz.core.readers.vdb_header import read_vdb_header

        header = read_vdb_header(path)
        bounds = []
        for grid in header.grids:
            bounds += [grid.descriptor_position, grid.grid_position, grid.block_position, grid.end_position]
        return header.grids[0].grid_position if header.grids else len(data), bounds
    if data.startswith(b"<?xml") or data.startswith(b"<VTKFile") or data.startswith(b"<Xdmf"):
        marker = data.find(b"<AppendedData")
        end = data.find(b"_", marker) + 1 if marker >= 0 else len(data)
        return end, [m.start() for m in re.finditer(rb"<", data[:end])]
    if data.startswith(b"# vtk DataFile"):
        for key in (b"LOOKUP_TABLE default\n", b"\nPOINTS ", b"\nCELLS "):
            at = data.find(key)
            if at >= 0:
                return data.find(b"\n", at + 1) + 1, []
    if data.startswith(b"NRRD"):
        at = data.find(b"\n\n")
        return (at + 2 if at >= 0 else len(data)), []
    if data.startswith(b"$MeshFormat"):
        return data.find(b"$EndMeshFormat") + 15, [m.start() for m in re.finditer(rb"\n\$", data)]
    if name.endswith(".mrc"):
        return 1024 + struct.unpack("<i", data[92:96])[0], []
    if _text_like(data):
        return len(data), []
    return None, []


# -- mutations -----------------------------------------------------------------------------------


def _truncations(seed: Seed, data: bytes) -> list[tuple[str, bytes, str]]:
    """Cuts at every byte of the header and at every structure boundary (and one byte either side)."""
    header, bounds = structure(seed, data)
    n = len(data)
    cuts = set(range(0, min(header, HEADER_EVERY_BYTE) + 1))
    cuts |= set(range(HEADER_EVERY_BYTE, header + 1, HEADER_STRIDE))
    if _text_like(data[:header]):
        cuts |= {m.end() for m in re.finditer(rb"\n", data[:header])}
    for b in bounds:
        cuts |= {b - 1, b, b + 1}
    cuts.add(n - 1)
    valid = set()
    if seed.valid_cuts:
        for match in re.finditer(seed.valid_cuts, data):
            valid |= {match.end(), match.end() - (match.group(0).endswith(b"\n"))}
    return [
        (f"truncated at {cut}/{n}", data[:cut], "any" if cut in valid else seed.truncation_oracle)
        for cut in sorted(c for c in cuts if 0 <= c < n)
    ]


def _found(head: bytes, needle: bytes, width: int) -> list[int]:
    """Where ``needle`` stands in ``head`` at offsets aligned to its width (fields are), the first three."""
    return [m.start() for m in re.finditer(re.escape(needle), head) if m.start() % width == 0][:3]


def _dimension_pokes(data: bytes, numbers, header: int) -> list[tuple[str, bytes, str]]:
    """The seed's dimensions and counts found as aligned integers in a binary header (its first
    ``header`` bytes), made 0, negative, huge or the type's largest, one more and one fewer; all
    of them 1200 at once (a 1200^3 claim). Blind: the values and shapes must stay the same."""
    out = []
    head = data[: min(header, 4096)]
    for value, kinds in numbers:
        for fmt in kinds:
            width = np.dtype(fmt).itemsize
            needle = np.array([value], dtype=fmt).tobytes()
            for at in _found(head, needle, width):
                info = np.iinfo(fmt)
                for label, new in (
                    ("zero", 0),
                    ("negative", -3),
                    ("huge", 1200),
                    ("max", info.max),
                    ("one more", value + 1),
                    ("one fewer", value - 1),
                ):
                    if not info.min <= new <= info.max:
                        continue
                    patch = np.array([new], dtype=fmt).tobytes()
                    out.append(
                        (f"{value}->{label} ({fmt}@{at})", data[:at] + patch + data[at + width :], "same-values")
                    )
    dims = [v for v, _ in numbers if v in SHAPE]
    if len(dims) == 3:
        for fmt in ("<i4", "<i2", "<i8", ">i4", ">i2"):
            at = [
                next(iter(_found(head, np.array([v], dtype=fmt).tobytes(), np.dtype(fmt).itemsize)), -1) for v in SHAPE
            ]
            if all(a >= 0 for a in at) and len(set(at)) == 3:
                buf = bytearray(data)
                for a in at:
                    buf[a : a + np.dtype(fmt).itemsize] = np.array([1200], dtype=fmt).tobytes()
                out.insert(0, (f"all dims 1200 ({fmt})", bytes(buf), "same-values"))
    return out


def _float_pokes(data: bytes, numbers, header: int) -> list[tuple[str, bytes, str]]:
    """The seed's spacings found as aligned floats in a binary header, set to each of
    FIELD_VALUES. Blind (the field found may be another that holds the same number): the values
    and shapes must stay the same, or the file be refused."""
    out = []
    head = data[: min(header, 4096)]
    for value, kinds in numbers:
        for fmt in kinds:
            needle = np.array([value], dtype=fmt).tobytes()
            for at in _found(head, needle, len(needle)):
                for label, new, _, _oracle in FIELD_VALUES:
                    patch = np.array([new], dtype=fmt).tobytes()
                    poked = data[:at] + patch + data[at + len(patch) :]
                    out.append((f"{value}->{label} ({fmt}@{at})", poked, "same-values"))
    return out


def _structured_pokes(data: bytes, dtype: np.dtype, offset: int, fields) -> list[tuple[str, bytes, str]]:
    """Each of ``fields`` (name: oracle for a finite change, or None to skip finite changes) of a
    header laid out as numpy ``dtype`` at ``offset``, set to each of FIELD_VALUES it can hold."""
    out = []
    for name, changed in fields.items():
        if name not in dtype.names:
            continue
        kind, at = dtype.fields[name][0], dtype.fields[name][1] + offset
        base = kind.base
        count = max(1, int(np.prod(kind.shape)))
        for label, as_float, as_int, oracle in FIELD_VALUES:
            if base.kind == "f":
                new = as_float
            elif as_int is not None and base.kind in "iu":
                info = np.iinfo(base)
                new = min(max(as_int, info.min), info.max)
            else:
                continue
            if oracle != "same":
                if changed is None:
                    continue
                oracle = changed
            for element in range(min(count, 3)):
                where = at + element * base.itemsize
                patch = np.array([new], dtype=base).tobytes()
                if where + len(patch) <= len(data):
                    out.append(
                        (f"{name}[{element}]={label}", data[:where] + patch + data[where + len(patch) :], oracle)
                    )
    return out


# Header fields of the formats whose libraries give their layout, and what a finite change
# must leave the same ("same-values": the values; placement fields may move them; "any":
# a legitimate change of the values, e.g. a scale factor; None: not poked with finite values).
NIFTI_FIELDS = {
    "sizeof_hdr": "same-values", "dim": "same-values", "datatype": "same-values", "bitpix": "same-values",
    "pixdim": "same-values", "vox_offset": "same-values", "scl_slope": "any", "scl_inter": "any",
    "qform_code": "same-values", "sform_code": "same-values", "quatern_b": "same-values", "qoffset_x": "same-values",
    "srow_x": "same-values", "srow_y": "same-values", "cal_max": "same", "intent_code": "any",
    "xyzt_units": "same-values",
}  # fmt: skip
MGH_FIELDS = {"version": "same-values", "dims": "same-values", "type": "same-values", "goodRASFlag": "same-values",
              "delta": "same-values", "Mdc": "same-values", "Pxyz_c": "same-values"}  # fmt: skip
MRC_FIELDS = {
    "nx": "same-values", "ny": "same-values", "nz": "same-values", "mode": "same-values", "nxstart": "same-values",
    "mx": "same-values", "cella": "same-values", "mapc": "same-values", "mapr": "same-values",
    "nsymbt": "same-values", "origin": "same-values", "dmin": "same", "rms": "same",
}  # fmt: skip


def _library_pokes(seed: Seed, data: bytes) -> list[tuple[str, bytes, str]]:
    """Header fields poked through the layout the format's own library describes."""
    path = seed.folder / seed.target
    name = path.name.lower()
    try:
        if name.endswith((".nii", ".hdr")) and len(data) >= 348:
            import nibabel

            size = struct.unpack("<i", data[:4])[0]
            header = nibabel.Nifti2Header if size == 540 else nibabel.Nifti1Header
            if name.endswith(".hdr") and data[344:348] not in (b"ni1\x00", b"n+1\x00"):
                header = nibabel.AnalyzeHeader
            return _structured_pokes(data, header.template_dtype, 0, NIFTI_FIELDS)
        if name.endswith(".mgh"):
            from nibabel.freesurfer.mghformat import MGHHeader

            return _structured_pokes(data, MGHHeader.template_dtype, 0, MGH_FIELDS)
        if name.endswith(".mrc"):
            import mrcfile

            return _structured_pokes(data, mrcfile.dtypes.HEADER_DTYPE, 0, MRC_FIELDS)
        if name.endswith(".dcm"):
            return _dicom_pokes(path)
        if data[:4] in (b"II*\x00", b"MM\x00*"):
            return _tiff_pokes(path, data)
        if data.startswith(b"\x20BDV"):
            return _vdb_pokes(path, data)
    except Exception:  # noqa: BLE001  (a seed the describing library cannot take: no such pokes)
        return []
    return []


TIFF_TAGS = {
    "ImageWidth": "same-values", "ImageLength": "same-values", "BitsPerSample": "same-values",
    "Compression": "same-values", "PhotometricInterpretation": "same-values", "StripOffsets": "same-values",
    "SamplesPerPixel": "same-values", "RowsPerStrip": "same-values", "StripByteCounts": "same-values",
    "PlanarConfiguration": "same-values", "SampleFormat": "any", "XResolution": "same-values",
}  # fmt: skip


def _tiff_pokes(path: Path, data: bytes) -> list[tuple[str, bytes, str]]:
    import tifffile

    out = []
    with tifffile.TiffFile(path) as tif:
        page = tif.pages[0]
        for tag, changed in TIFF_TAGS.items():
            entry = page.tags.get(tag)
            if entry is None or int(entry.dtype) not in (3, 4):
                continue
            fmt = ("<" if tif.byteorder == "<" else ">") + {3: "H", 4: "I"}[int(entry.dtype)]
            for label, value in (("0", 0), ("one more", int(np.atleast_1d(entry.value)[0]) + 1), ("3", 3), ("99", 99),
                                 ("huge", 0xFFFF if fmt.endswith("H") else 0xFFFFFFF0)):  # fmt: skip
                poked = bytearray(data)
                struct.pack_into(fmt, poked, entry.valueoffset, value)
                out.append((f"tag {tag}={label}", bytes(poked), changed))
    return out


DICOM_FIELDS = (
    ("Rows", ("0", 0), ("huge", 65535), ("one more", None)),
    ("Columns", ("0", 0), ("huge", 65535)),
    ("BitsAllocated", ("0", 0), ("3", 3), ("64", 64)),
    ("SamplesPerPixel", ("0", 0), ("3", 3)),
    ("NumberOfFrames", ("0", "0"), ("negative", "-3"), ("huge", "99999999"), ("fractional", "2.5"), ("NaN", "nan")),
    ("PixelSpacing", ("NaN", ["nan", "1"]), ("Inf", ["inf", "1"]), ("0", ["0", "0"]), ("negative", ["-1", "1"])),
    ("ImagePositionPatient", ("NaN", ["nan", "0", "0"]), ("Inf", ["0", "inf", "0"])),
    ("ImageOrientationPatient", ("NaN", ["nan", "0", "0", "0", "1", "0"]), ("0", ["0"] * 6)),
    ("SliceThickness", ("NaN", "nan"), ("Inf", "inf"), ("0", "0"), ("negative", "-5")),
    ("GridFrameOffsetVector", ("NaN", None), ("fractional", None)),
)


def _dicom_pokes(path: Path) -> list[tuple[str, bytes, str]]:
    """DICOM elements set to bad values through pydicom (written without its validation)."""
    import io

    import pydicom
    from pydicom import config

    out = []
    config.settings.writing_validation_mode = config.IGNORE
    config.settings.reading_validation_mode = config.IGNORE
    try:
        for keyword, *values in DICOM_FIELDS:
            original = pydicom.dcmread(path)
            if keyword not in original:
                continue
            for label, value in values:
                dataset = pydicom.dcmread(path)
                if value is None and keyword == "Rows":
                    value = int(dataset.Rows) + 1
                if value is None:  # the frame offsets: one of them made NaN or fractional
                    offsets = [str(v) for v in dataset.GridFrameOffsetVector]
                    offsets[1] = "nan" if label == "NaN" else "2.5"
                    value = offsets
                try:
                    dataset[keyword].value = value
                    buffer = io.BytesIO()
                    dataset.save_as(buffer)
                except Exception:  # noqa: BLE001  (a value pydicom cannot write for this VR)
                    continue
                oracle = "same" if label in ("NaN", "Inf") else "same-values"
                out.append((f"{keyword}={label}", buffer.getvalue(), oracle))
    finally:
        config.settings.writing_validation_mode = config.WARN
        config.settings.reading_validation_mode = config.WARN
    return out


def _vdb_pokes(path: Path, data: bytes) -> list[tuple[str, bytes, str]]:
    """An OpenVDB file's version, counts and grid positions set to bad values (vdb_header's layout)."""
    load_volviz()
    from volviz.core.readers.vdb_header import read_vdb_header

    header = read_vdb_header(path)
    size = len(data)
    out = []

    def poke(label, at, fmt, value):
        buf = bytearray(data)
        struct.pack_into(fmt, buf, at, value)
        out.append((label, bytes(buf), "same-values"))

    for value in (0, 100, 1 << 30):
        poke(f"file version={value}", 8, "<I", value)
    for grid in header.grids[:2]:
        at = grid.grid_position - 24
        for offset, what in ((0, "grid"), (8, "block"), (16, "end")):
            for label, value in (("0", 0), ("negative", -1), ("past the end", size + 1), ("one fewer", None)):
                current = struct.unpack_from("<q", data, at + offset)[0]
                poke(f"{grid.name} {what} position={label}", at + offset, "<q", current - 1 if value is None else value)
    if header.grids:
        count_at = header.grids[0].descriptor_position - 4
        for value in (0, 3, -1, 1 << 30):
            poke(f"grid count={value}", count_at, "<i", value)
    return out


def _number_variants(token: str):
    for label, text, oracle in TEXT_VALUES:
        whole = token.lstrip("+-").split(".")[0] or "0"
        yield label, text.format(x=whole), oracle


def _text_pokes(seed: Seed, data: bytes) -> list[tuple[str, bytes, str]]:
    """The numbers of the text header's fields (``seed.text_fields``, a regex of lines or
    attributes), each set to each of TEXT_VALUES."""
    if not seed.text_fields:
        return []
    header, _ = structure(seed, data)
    head = data[: max(header, 1)].decode("latin-1")
    out = []
    for match in re.finditer(seed.text_fields, head, re.MULTILINE):
        for number in list(re.finditer(r"[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?", match.group(0)))[:6]:
            start, end = match.start() + number.start(), match.start() + number.end()
            if head[max(0, start - 1)].isalpha():
                continue  # part of a name (NumberOfPoints="..." keeps its digits; Float32 does not)
            for label, text, oracle in _number_variants(number.group(0)):
                if label == "NaN" and seed.nan_defined and re.match(seed.nan_defined, match.group(0)):
                    oracle = "same-values"  # a meaning the format gives NaN: the placement may change
                poked = data[:start] + text.encode() + data[end:]
                out.append((f"{match.group(0)[:30]!r} number {number.group(0)}->{label}", poked, oracle))
    return out


def _xml_attribute_pokes(data: bytes) -> list[tuple[str, bytes]]:
    """A VTK XML file's attributes that VTK takes on trust, made what crashed it (components
    huge, negative or zero; a String type where numbers are read) or left memory
    uninitialised (a piece smaller than the whole extent)."""
    if not data.startswith(b"<?xml") and b"<VTKFile" not in data[:512]:
        return []
    out = []
    tag = re.search(rb"<DataArray [^>]*>", data)
    if tag:
        for label, components in (("huge", b"1000000000"), ("negative", b"-3"), ("zero", b"0")):
            poked = tag.group(0).replace(b"<DataArray ", b'<DataArray NumberOfComponents="' + components + b'" ', 1)
            out.append((f"NumberOfComponents {label}", data.replace(tag.group(0), poked, 1)))
        out.append(
            ("type String", data.replace(tag.group(0), re.sub(rb'type="\w+"', b'type="String"', tag.group(0)), 1))
        )
    piece = re.search(rb'<Piece Extent="([^"]*)"', data)
    if piece:
        smaller = b" ".join(piece.group(1).split()[:5]) + b" 0"
        out.append(("piece smaller than the whole extent", data.replace(piece.group(1), smaller, 1)))
    points = re.search(rb'NumberOfPoints="\d+"', data)
    if points:
        out.append(("NumberOfPoints huge", data.replace(points.group(0), b'NumberOfPoints="99999999999999"', 1)))
        out.append(("NumberOfPoints 2e9", data.replace(points.group(0), b'NumberOfPoints="2000000000"', 1)))
    return out


def deterministic_mutations(seed: Seed, data: bytes) -> list[tuple[str, bytes, str]]:
    """Every deterministic mutation of a seed's target: (what was done, the bytes, the oracle)."""
    out = [("empty", b"", "any"), ("garbage appended", data + bytes(range(97)), "any")]
    out += [(what, mutated, "any") for what, mutated in _xml_attribute_pokes(data)]
    out += _library_pokes(seed, data)
    out += _text_pokes(seed, data)
    numbers = seed.binary_numbers or (DIMS if seed.kind == "grid" else ())
    if not _text_like(data):
        header, _ = structure(seed, data)
        out += _dimension_pokes(data, numbers, header)
        if seed.kind == "grid":
            out += _float_pokes(data, SPACINGS, header)
    out += _truncations(seed, data)
    return out


def mutations(seed: Seed, data: bytes, rng, count: int | None, flips: int = 0) -> list[tuple[str, bytes, str]]:
    """The deterministic mutations (all when ``count`` is None, else ``count`` of them: the first
    few kinds always, the rest sampled) and ``flips`` cases of random bytes flipped (at least
    enough to make up ``count``)."""
    everything = deterministic_mutations(seed, data)
    if count is not None and len(everything) > count:
        keep = everything[:2]
        rest = everything[2:]
        everything = keep + rng.sample(rest, max(0, count - len(keep)))
    out = list(everything)
    wanted = flips if count is None else max(flips, count - len(out))
    n = len(data)
    for _ in range(wanted):
        if not n:
            break
        buf = bytearray(data)
        region = min(n, 1024) if rng.random() < 0.8 else n
        count_flipped = rng.choice((1, 2, 4, 16))
        for _ in range(count_flipped):
            buf[rng.randrange(region)] = rng.randrange(256)
        out.append((f"{count_flipped} byte(s) flipped", bytes(buf), "any"))
    return out


def cases(folder: Path, per_seed: int | None, seed: int = 0, only=None, flips: int = 0) -> list[Case]:
    """Each seed as written, then its mutated cases (``per_seed`` a seed, or every deterministic
    one when None, plus ``flips`` random ones), written under ``folder``."""
    rng = random.Random(seed)
    out = []
    for source in seeds(folder / "seeds", only):
        options = json.dumps(source.options)
        name = re.sub(r"[^\w.-]", "_", source.name).replace(".", "_")
        out.append(Case(source.name, source.kind, AS_WRITTEN, str(source.folder / source.read), options))
        data = (source.folder / source.target).read_bytes()
        for n, (what, mutated, oracle) in enumerate(mutations(source, data, rng, per_seed, flips)):
            case_dir = folder / "cases" / name / f"{n:05d}"
            _linked_copy(source.folder, case_dir, source.target, mutated)
            out.append(Case(source.name, source.kind, what, str(case_dir / source.read), options, oracle))
        special = folder / "cases" / name / "dir"
        (special / Path(source.read).name).mkdir(parents=True, exist_ok=True)
        out.append(Case(source.name, source.kind, "a directory with the name", str(special / Path(source.read).name)))
    return out


def _linked_copy(source: Path, copy: Path, target: str, mutated: bytes) -> None:
    """``source``'s files under ``copy``, hard-linked (no bytes copied), but ``target`` written
    as ``mutated``."""
    for item in sorted(source.rglob("*")):
        relative = item.relative_to(source)
        there = copy / relative
        if item.is_dir():
            there.mkdir(parents=True, exist_ok=True)
            continue
        there.parent.mkdir(parents=True, exist_ok=True)
        if relative.as_posix() == target:
            there.write_bytes(mutated)
        else:
            try:
                os.link(item, there)
            except OSError:
                shutil.copy(item, there)
    copy.mkdir(parents=True, exist_ok=True)


def load_volviz():
    """The source tree as the package ``volviz`` (as conftest and the worker load it)."""
    if "volviz" in sys.modules:
        return sys.modules["volviz"]
    import importlib.util

    root = HERE.parent
    spec = importlib.util.spec_from_file_location(
        "volviz", root / "__init__.py", submodule_search_locations=[str(root)]
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules["volviz"] = module
    spec.loader.exec_module(module)
    return module


# -- running -------------------------------------------------------------------------------------


class Worker:
    """One child process reading cases from stdin, one JSON line out per case."""

    def __init__(self, memory_limit: int = MEMORY_LIMIT, home: Path | None = None):
        self.memory_limit = memory_limit
        self.home = home
        self.proc = None

    def start(self):
        env = dict(os.environ, VOLVIZ_FUZZ_MEMORY=str(self.memory_limit), PYTHONUNBUFFERED="1")
        if self.home is not None:  # where Blender keeps its user files when the worker reads a VDB
            self.home.mkdir(parents=True, exist_ok=True)
            env["HOME"] = str(self.home)
        self.proc = subprocess.Popen(
            [sys.executable, str(WORKER)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            env=env,
        )
        ready = self._read_line(120.0)
        if ready is None or json.loads(ready).get("ready") is not True:
            raise RuntimeError(f"the fuzz worker did not start: {ready!r}")

    def _read_line(self, timeout: float):
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
        return self.proc.stdout.readline() if ready else None

    def run(self, case: Case, timeout: float = TIMEOUT_S) -> dict:
        if self.proc is None or self.proc.poll() is not None:
            self.start()
        request = {"kind": case.kind, "path": case.path, "options": json.loads(case.options)}
        self.proc.stdin.write(json.dumps(request) + "\n")
        self.proc.stdin.flush()
        line = self._read_line(timeout)
        if line is None:
            self.stop()
            return {"outcome": "hang", "detail": f"no answer in {timeout:g} s"}
        if not line:
            code = self.proc.wait()
            self.proc = None
            return {"outcome": "crash", "detail": f"exit status {code}"}
        return json.loads(line)

    def stop(self):
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()
            self.proc = None


def run_cases(all_cases, timeout: float = TIMEOUT_S, progress=None, workers: int = 1, home=None) -> list:
    """[(case, result)] of every case, read by ``workers`` child processes at once, each result
    judged against its seed's own read (``judge``)."""
    all_cases = list(all_cases)
    results: list = [None] * len(all_cases)
    lock = threading.Lock()
    done = [0]
    queue = list(range(len(all_cases)))
    queue.reverse()

    def serve(number: int):
        worker = Worker(home=None if home is None else Path(home) / f"worker{number}")
        try:
            while True:
                with lock:
                    if not queue:
                        return
                    index = queue.pop()
                result = worker.run(all_cases[index], timeout)
                with lock:
                    results[index] = result
                    done[0] += 1
                    if progress:
                        progress(done[0], len(all_cases))
        finally:
            worker.stop()

    threads = [threading.Thread(target=serve, args=(k,)) for k in range(max(1, workers))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return judge(list(zip(all_cases, results, strict=True)))


def judge(results) -> list:
    """Each clean case whose oracle says it must read as its seed does ("same": the digest of its
    values and placement; "same-values": of its values and shapes) and does not: ``lied``."""
    seeds_read = {case.fmt: result for case, result in results if case.mutation == AS_WRITTEN}
    judged = []
    for case, result in results:
        seed = seeds_read.get(case.fmt, {})
        if case.oracle != "any" and result.get("outcome") == "clean" and seed.get("outcome") == "clean":
            key = "digest" if case.oracle == "same" else "values"
            if result.get(key) != seed.get(key):
                result = dict(result)
                result["outcome"] = "lied"
                result["detail"] = (
                    f"read clean as other data than the seed's ({case.oracle}: {result.get('detail')}; the seed: "
                    f"{seed.get('detail')})"
                )
        judged.append((case, result))
    return judged


def summary(results) -> str:
    """A table of counts per seed format and outcome."""
    counts = Counter((case.fmt, result["outcome"]) for case, result in results)
    outcomes = ["clean", "refused", *BAD]
    formats = sorted({case.fmt for case, _ in results})
    lines = ["| format | " + " | ".join(outcomes) + " |", "|---" * (len(outcomes) + 1) + "|"]
    for fmt in formats:
        lines.append(f"| {fmt} | " + " | ".join(str(counts[(fmt, o)]) for o in outcomes) + " |")
    lines.append("| all | " + " | ".join(str(sum(counts[(f, o)] for f in formats)) for o in outcomes) + " |")
    return "\n".join(lines)


def failures(results):
    """Failed cases, and seeds that did not read clean as written (the harness's own fault)."""
    bad = [(case, result) for case, result in results if result["outcome"] in BAD]
    bad += [
        (c, r) for c, r in results if c.mutation == AS_WRITTEN and r["outcome"] != "clean" and r["outcome"] not in BAD
    ]
    return bad


def elapsed(start: float) -> str:
    return f"{time.perf_counter() - start:.1f} s"
