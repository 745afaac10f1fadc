"""The fuzz harness (#22): valid seed files written with each format's own library (or
shipped by it), mutated (truncations, byte flips, dimensions made huge or negative,
appended garbage, wrong types, empty files, directories), each case read by VolViz's
readers in a child process with a memory limit and a timeout.

Outcomes: ``clean`` (read, every value finite) and ``refused`` (a ``VolVizError``) are
fine; ``traceback`` (any other exception), ``memory`` (the read hit the memory limit),
``crash`` (the process died), ``hang`` (past the timeout) and ``nonfinite`` (NaN or Inf
read as data) are failures. ``tests/test_fuzz.py`` runs a bounded set in the suite;
``scripts/fuzz.py`` runs as many as asked and prints counts per format and outcome.
"""

from __future__ import annotations

import gzip
import json
import os
import random
import re
import select
import shutil
import subprocess
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
WORKER = HERE / "fuzz_worker.py"
SHAPE = (6, 5, 4)
MEMORY_LIMIT = 3 << 30  # bytes of address space per worker: a 1200^3 float64 read cannot fit
TIMEOUT_S = 20.0
BAD = ("traceback", "memory", "crash", "hang", "nonfinite")


@dataclass(frozen=True)
class Case:
    fmt: str  # seed name
    kind: str  # grid, particles, fe
    mutation: str
    path: str  # the file (or folder) handed to the reader


# -- seeds ---------------------------------------------------------------------------------------


def _grid() -> np.ndarray:
    return (np.arange(np.prod(SHAPE), dtype=np.float32).reshape(SHAPE) / 10.0 + 0.5).astype(np.float32)


def seed_files(folder: Path) -> dict:
    """{seed name: (kind, path)} of valid files, each written by its format's own library."""
    import h5py
    import meshio
    import mrcfile
    import nibabel
    import nrrd
    import tifffile

    folder.mkdir(parents=True, exist_ok=True)
    grid = _grid()
    seeds = {}

    def put(name, kind, path):
        seeds[name] = (kind, path)

    np.save(folder / "grid.npy", grid)
    put("npy", "grid", folder / "grid.npy")
    np.savez_compressed(folder / "grid.npz", density=grid)
    put("npz", "grid", folder / "grid.npz")
    nibabel.save(nibabel.Nifti1Image(grid, np.diag([0.5, 0.5, 0.5, 1.0])), folder / "grid.nii")
    put("nii", "grid", folder / "grid.nii")
    nibabel.save(nibabel.Nifti1Image(grid, np.eye(4)), folder / "grid.nii.gz")
    put("nii.gz", "grid", folder / "grid.nii.gz")
    single = (folder / "grid.nii").read_bytes()  # two gzip members, as bgzip writes them
    (folder / "members.nii.gz").write_bytes(gzip.compress(single[:400]) + gzip.compress(single[400:]))
    put("nii.bgz", "grid", folder / "members.nii.gz")
    nibabel.save(nibabel.MGHImage(grid, np.eye(4)), folder / "grid.mgz")
    put("mgz", "grid", folder / "grid.mgz")
    nrrd.write(str(folder / "raw.nrrd"), grid, {"encoding": "raw"})
    put("nrrd", "grid", folder / "raw.nrrd")
    nrrd.write(str(folder / "gz.nrrd"), grid, {"encoding": "gzip"})
    put("nrrd.gz", "grid", folder / "gz.nrrd")
    nrrd.write(str(folder / "detached.nhdr"), grid, {"encoding": "raw"}, detached_header=True)
    put("nhdr", "grid", folder / "detached.nhdr")
    tifffile.imwrite(folder / "stack.tif", np.ascontiguousarray(grid.transpose(2, 1, 0)), imagej=True)
    put("tiff", "grid", folder / "stack.tif")
    stack = np.ascontiguousarray(grid.transpose(2, 1, 0))
    tifffile.imwrite(folder / "zlib.tif", stack, compression="zlib", photometric="minisblack")
    put("tiff.zlib", "grid", folder / "zlib.tif")
    tifffile.imwrite(folder / "lzw.tif", stack, compression="lzw", photometric="minisblack")
    put("tiff.lzw", "grid", folder / "lzw.tif")
    with mrcfile.new(folder / "map.mrc") as mrc:
        mrc.set_data(np.ascontiguousarray(grid.transpose(2, 1, 0)))
        mrc.voxel_size = 1.5
    put("mrc", "grid", folder / "map.mrc")
    _dicom_seed(folder, put)
    _vtk_seed(folder, grid, put)

    n = 40
    rng = np.random.default_rng(7)
    xyz = rng.random((n, 3))
    table = np.column_stack([xyz, np.full(n, 0.1), np.full(n, 0.01)])
    np.savetxt(folder / "particles.csv", table, delimiter=",", header="x,y,z,h,m", comments="")
    put("csv", "particles", folder / "particles.csv")
    np.savez(folder / "particles.npz", x=xyz[:, 0], y=xyz[:, 1], z=xyz[:, 2], h=table[:, 3], m=table[:, 4])
    put("particles.npz", "particles", folder / "particles.npz")
    with h5py.File(folder / "snap.hdf5", "w") as f:
        header = f.create_group("Header")
        header.attrs["NumPart_ThisFile"] = np.array([n, 0, 0, 0, 0, 0])
        header.attrs["MassTable"] = np.zeros(6)
        header.attrs["BoxSize"] = 1.0
        gas = f.create_group("PartType0")
        gas["Coordinates"] = xyz
        gas["SmoothingLength"] = table[:, 3]
        gas["Masses"] = table[:, 4]
        gas["Density"] = np.ones(n)
    put("hdf5", "particles", folder / "snap.hdf5")

    cloud = meshio.Mesh(xyz, [("vertex", np.arange(n)[:, None])], point_data={"h": table[:, 3], "m": table[:, 4]})
    cloud.write(folder / "particles.ply", binary=True)
    put("ply", "particles", folder / "particles.ply")

    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=np.float64)
    cells = [("tetra", np.array([[0, 1, 2, 3], [1, 2, 3, 4]]))]
    mesh = meshio.Mesh(points, cells, point_data={"temperature": np.arange(5, dtype=np.float64)})
    mesh.write(folder / "mesh.vtu", binary=False)
    put("vtu", "fe", folder / "mesh.vtu")
    mesh.write(folder / "mesh.msh", file_format="gmsh", binary=True)
    put("msh", "fe", folder / "mesh.msh")
    from exodus_files import write_exodus

    tetra = [("TETRA", np.array([[0, 1, 2, 3], [1, 2, 3, 4]]))]
    write_exodus(
        folder / "mesh.exo", points, tetra, [0.0], nodal={"temperature": np.arange(5.0)[None]}, fmt="NETCDF3_CLASSIC"
    )
    put("exodus", "fe", folder / "mesh.exo")
    return seeds


def _dicom_seed(folder: Path, put) -> None:
    """pydicom's own CT_small.dcm, alone in a folder (a .dcm is read with its series)."""
    from pydicom.data import get_testdata_file

    dicom = folder / "dicom"
    dicom.mkdir(exist_ok=True)
    shutil.copy(get_testdata_file("CT_small.dcm"), dicom / "ct.dcm")
    put("dcm", "grid", dicom / "ct.dcm")


def _vtk_seed(folder: Path, grid: np.ndarray, put) -> None:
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
    for name, writer in (("image.vti", vtk.vtkXMLImageDataWriter()), ("legacy.vtk", vtk.vtkStructuredPointsWriter())):
        writer.SetFileName(str(folder / name))
        writer.SetInputData(image)
        if name.endswith(".vtk"):
            writer.SetFileTypeToBinary()
        writer.Write()
        put(name.split(".")[-1], "grid", folder / name)
    # Particles as VTK PolyData: points, a mass and a smoothing length per point.
    rng = np.random.default_rng(3)
    points = vtk.vtkPoints()
    points.SetData(numpy_support.numpy_to_vtk(rng.random((50, 3)), deep=True))
    poly = vtk.vtkPolyData()
    poly.SetPoints(points)
    for field, values in (("mass", np.full(50, 0.02)), ("h", np.full(50, 0.1))):
        array = numpy_support.numpy_to_vtk(values, deep=True)
        array.SetName(field)
        poly.GetPointData().AddArray(array)
    writer = vtk.vtkXMLPolyDataWriter()
    writer.SetFileName(str(folder / "points.vtp"))
    writer.SetInputData(poly)
    writer.Write()
    put("vtp", "particles", folder / "points.vtp")


# -- mutations -----------------------------------------------------------------------------------


def _dimension_pokes(data: bytes, rng) -> list[tuple[str, bytes]]:
    """The seed's dimensions (6, 5, 4) found as integers in the header, made huge or negative."""
    out = []
    head = data[:2048]
    for value in SHAPE:
        for fmt, width in (("<i4", 4), ("<i2", 2), ("<i8", 8), (">i4", 4), (">i2", 2)):
            needle = np.array([value], dtype=fmt).tobytes()
            at = head.find(needle)
            if at < 0:
                continue
            for label, new in (("huge", 1200), ("negative", -3), ("zero", 0), ("max", np.iinfo(fmt).max)):
                patch = np.array([new], dtype=fmt).tobytes()
                out.append((f"dim {value}->{label} ({fmt}@{at})", data[:at] + patch + data[at + width :]))
        text = f" {value}".encode()
        at = head.find(text)
        if at >= 0:
            for label, new in (("huge", b" 1200000"), ("negative", b" -3"), ("word", b" x")):
                out.append((f"text dim {value}->{label}", data[:at] + new + data[at + len(text) :]))
    for fmt, width in (("<i4", 4), ("<i2", 2), ("<i8", 8), (">i4", 4), (">i2", 2)):
        needles = [np.array([v], dtype=fmt).tobytes() for v in SHAPE]
        at = [head.find(n) for n in needles]
        if all(a >= 0 for a in at) and len(set(at)) == 3:  # every dimension 1200: a 1200^3 claim
            buf = bytearray(data)
            for a in at:
                buf[a : a + width] = np.array([1200], dtype=fmt).tobytes()
            out.insert(0, (f"all dims 1200 ({fmt})", bytes(buf)))
    text = " ".join(str(v) for v in SHAPE).encode()
    if head.find(text) >= 0:
        out.insert(0, ("text dims 1200^3", data.replace(text, b"1200 1200 1200", 1)))
    rng.shuffle(out)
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
    return out


def mutations(data: bytes, rng, count: int) -> list[tuple[str, bytes]]:
    """Up to ``count`` mutated copies of ``data``: (what was done, the bytes)."""
    n = len(data)
    out = [
        ("empty", b""),
        ("one byte", data[:1]),
        ("garbage appended", data + bytes(rng.randrange(256) for _ in range(97))),
    ]
    for frac in (0.05, 0.25, 0.5, 0.75, 0.95):
        cut = max(1, int(n * frac))
        out.append((f"truncated at {cut}/{n}", data[:cut]))
    out.append((f"truncated at {n - 1}/{n}", data[: n - 1]))
    out += _xml_attribute_pokes(data)
    out += _dimension_pokes(data, rng)
    while len(out) < count:
        buf = bytearray(data)
        region = min(n, 1024) if rng.random() < 0.8 else n
        flips = rng.choice((1, 2, 4, 16))
        for _ in range(flips):
            buf[rng.randrange(region)] = rng.randrange(256)
        out.append((f"{flips} byte(s) flipped", bytes(buf)))
    return out[:count]


def cases(folder: Path, per_seed: int, seed: int = 0, only=None) -> list[Case]:
    """Mutated cases of every seed (or of the ``only`` seeds), written under ``folder``."""
    rng = random.Random(seed)
    seeds = seed_files(folder / "seeds")
    out = []
    for name, (kind, path) in seeds.items():
        if only and name not in only:
            continue
        path = Path(path)
        data = path.read_bytes()
        for n, (what, mutated) in enumerate(mutations(data, rng, per_seed)):
            case_dir = folder / "cases" / name.replace(".", "_") / f"{n:04d}"
            case_dir.mkdir(parents=True, exist_ok=True)
            if name == "nhdr":  # the detached data file beside its header, mutated instead
                shutil.copy(path, case_dir / path.name)
                raw = path.with_suffix(".raw") if path.with_suffix(".raw").exists() else None
                raw = raw or next(p for p in path.parent.iterdir() if p.stem == path.stem and p != path)
                (case_dir / raw.name).write_bytes(mutate_bytes(raw.read_bytes(), what, rng))
                target = case_dir / path.name
            else:
                target = case_dir / path.name
                target.write_bytes(mutated)
            out.append(Case(name, kind, what, str(target)))
        special = folder / "cases" / name.replace(".", "_") / "dir"
        (special / path.name).mkdir(parents=True, exist_ok=True)
        out.append(Case(name, kind, "a directory with the name", str(special / path.name)))
    return out


def mutate_bytes(data: bytes, what: str, rng) -> bytes:
    """The same kind of mutation applied to another file (a detached header's data)."""
    if what == "empty":
        return b""
    if what.startswith("truncated"):
        return data[: max(1, len(data) // 2)]
    if what == "garbage appended":
        return data + b"\x01" * 97
    buf = bytearray(data)
    for _ in range(4):
        buf[rng.randrange(len(buf))] = rng.randrange(256)
    return bytes(buf)


# -- running -------------------------------------------------------------------------------------


class Worker:
    """One child process reading cases from stdin, one JSON line out per case."""

    def __init__(self, memory_limit: int = MEMORY_LIMIT):
        self.memory_limit = memory_limit
        self.proc = None

    def start(self):
        env = dict(os.environ, VOLVIZ_FUZZ_MEMORY=str(self.memory_limit), PYTHONUNBUFFERED="1")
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
        self.proc.stdin.write(json.dumps({"kind": case.kind, "path": case.path}) + "\n")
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


def run_cases(all_cases, timeout: float = TIMEOUT_S, progress=None) -> list[tuple[Case, dict]]:
    worker = Worker()
    results = []
    try:
        for n, case in enumerate(all_cases):
            results.append((case, worker.run(case, timeout)))
            if progress:
                progress(n + 1, len(all_cases))
    finally:
        worker.stop()
    return results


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
    return [(case, result) for case, result in results if result["outcome"] in BAD]


def elapsed(start: float) -> str:
    return f"{time.perf_counter() - start:.1f} s"
