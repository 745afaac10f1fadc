"""Sizes that cannot fit are refused before anything is allocated: a grid file whose header
asks for more voxels than memory holds, a resampling grid past memory, through the core and
through the command line (its peak memory stays that of a start-up)."""

import json
import math
import os
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest
from test_sph_import import _write_csv

from volviz.core import memory_budget, sph_grid
from volviz.core.errors import VolVizError
from volviz.core.readers import read_grid
from volviz.core.readers.input_checks import MAX_VOXELS


def _edge_past_memory(factor: float = 2.0) -> int:
    """A cube edge whose float32 grid needs ``factor`` times what is available now, or past
    the voxel limit where that is smaller (a machine with more memory than 32 GiB)."""
    edge = math.ceil((factor * memory_budget.available_memory_bytes() / 4) ** (1 / 3))
    return min(edge, math.ceil(MAX_VOXELS ** (1 / 3)) + 1)


def _peak_traced(work, error=VolVizError) -> tuple[int, str]:
    """(peak bytes traced while ``work`` runs, the message of the ``error`` it raises)."""
    tracemalloc.start()
    try:
        with pytest.raises(error) as err:
            work()
        return tracemalloc.get_traced_memory()[1], str(err.value)
    finally:
        tracemalloc.stop()


def test_available_memory_is_the_kernels_estimate():
    # MemAvailable (free plus reclaimable page cache), not the free pages alone.
    with open("/proc/meminfo") as handle:
        fields = {line.split(":")[0]: int(line.split()[1]) * 1024 for line in handle}
    have = memory_budget.available_memory_bytes()
    assert have <= fields["MemTotal"]
    assert abs(have - fields["MemAvailable"]) <= 0.05 * fields["MemTotal"] or have < fields["MemAvailable"]


def test_a_grid_past_memory_is_refused_before_allocating():
    n = _edge_past_memory()
    peak, message = _peak_traced(lambda: sph_grid.make_grid((0, 0, 0), (1, 1, 1), resolution=n))
    assert peak < 1 << 20  # numpy's allocations are traced: nothing near n^3 was made
    assert "grid" in message and ("GiB" in message or "voxels" in message)


def test_a_grid_file_asking_for_too_much_is_refused_by_its_header(tmp_path):
    n = _edge_past_memory()
    (tmp_path / "huge.raw").write_bytes(bytes(1024))
    header = tmp_path / "huge.nhdr"
    header.write_text(
        f"NRRD0004\ntype: float\ndimension: 3\nsizes: {n} {n} {n}\nencoding: raw\nendian: little\ndata file: huge.raw\n"
    )
    peak, message = _peak_traced(lambda: read_grid(header))
    assert peak < 1 << 20
    assert "huge.nhdr" in message and ("GiB" in message or "voxels" in message)


def _run_for_rss(command, folder) -> tuple[int, int, str]:
    """(exit code, the process's peak resident bytes, its stdout) of one command line run,
    with its own Blender home."""
    with open(folder / "out.txt", "w") as out, open(folder / "err.txt", "w") as err:
        process = subprocess.Popen(
            command, stdout=out, stderr=err, env=dict(os.environ, VOLVIZ_BLENDER_HOME=str(folder / "home"))
        )
        _pid, status, usage = os.wait4(process.pid, 0)  # this process's own rusage
    return os.waitstatus_to_exitcode(status), usage.ru_maxrss * 1024, (folder / "out.txt").read_text()


def test_the_command_line_refuses_a_resolution_past_memory(tmp_path):
    # volviz resample-sph at an edge needing 1.25 times the available memory: exit 2 with the
    # reason, no VDB, and the process's peak that of the same command run at 8^3 voxels (its
    # start-up: bpy, the add-on, the GPU). Measured against that run, not a fixed size: where
    # malloc's huge pages back every allocation, a start-up's resident size is 3 GiB, not 0.4.
    from conftest import ROOT

    path = _write_csv(tmp_path / "snap.csv", n=500)
    n = _edge_past_memory(1.25)  # past memory, under the voxel limit (on up to 27 GiB free)
    command = [str(ROOT / "volviz"), "resample-sph", str(path), "--bounds", "0,-3,0,1,-2,1", "--json"]  # a cube
    (tmp_path / "small").mkdir()
    small = tmp_path / "small" / "x.vdb"
    code, startup_rss, _ = _run_for_rss([*command, "--out", str(small), "--resolution", "8"], tmp_path / "small")
    assert code == 0 and small.is_file()
    code, refused_rss, out = _run_for_rss(
        [*command, "--out", str(tmp_path / "x.vdb"), "--resolution", str(n)], tmp_path
    )
    assert code == 2, (tmp_path / "err.txt").read_text()[-2000:]
    error = json.loads(out.strip().splitlines()[-1])["error"]
    assert "GiB" in error or "voxels" in error
    assert not (tmp_path / "x.vdb").exists()
    # n^3 float32 voxels are more than 10 GiB; anything allocated for them shows here.
    assert refused_rss < startup_rss + (256 << 20), (refused_rss >> 20, startup_rss >> 20)


@pytest.mark.parametrize("kind", ["two voxels far apart", "one huge active tile"])
def test_a_sparse_vdb_whose_box_cannot_fit_is_refused_with_its_active_count(addon, tmp_path, kind):
    # VDBs are read densely over their active voxels' box: one whose box is petabytes (two
    # voxels 10^6 apart on every axis) or 4096^3 (one active tile) is refused before the box
    # is allocated, naming the file, the grid and its active voxels.
    vdb = addon.addon.bridge.vdb_format.openvdb_module()
    grid = vdb.FloatGrid()
    grid.name = "density"
    if kind == "two voxels far apart":
        accessor = grid.getAccessor()
        accessor.setValueOn((0, 0, 0), 1.0)
        accessor.setValueOn((10**6, 10**6, 10**6), 1.0)
        active = "2 active voxels"
    else:
        grid.fill((0, 0, 0), (4095, 4095, 4095), 1.0, True)
        active = f"{4096**3:,} active voxels"
    path = tmp_path / "sparse.vdb"
    vdb.write(str(path), grids=[grid])
    peak, message = _peak_traced(lambda: addon.addon.bridge.vdb_read.read_vdb(path), addon.core.errors.VolVizError)
    assert peak < 1 << 20
    assert "sparse.vdb" in message and "grid 'density'" in message and active in message


def test_a_grid_wider_than_the_gpus_3d_textures_is_refused_clearly(addon, gpu_info):
    # A grid that fits in memory but is wider than the GPU's largest 3D texture: the GPU
    # passes refuse it naming the limit and the CPU way, before making any texture (the
    # driver's own failure is an "unknown error").
    import numpy as np

    core = addon.core
    limit = addon.gpu_shaders.volume_fit.texture_limit()
    grid = core.sph_grid.ResampleGrid((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (limit + 1, 2, 2))
    particles = core.particles.Particles(np.array([[3.0, 0.5, 0.5]]), np.array([1.0]), np.array([0.6]))
    plan = core.sph_deposit.plan_deposit(particles, grid, ["density"], core.sph_deposit.DepositSettings())
    with pytest.raises(core.errors.VolVizError, match=f"largest 3D texture \\({limit} a side\\).*--backend cpu"):
        addon.gpu_shaders.sph_deposit.resample_gpu(plan)
    mesh_plan = type("Plan", (), {"grid": grid, "cell_count": 1})()
    with pytest.raises(core.errors.VolVizError, match="largest 3D texture"):
        addon.gpu_shaders.scan_convert.scan_convert_gpu(mesh_plan)


def test_a_resampling_whose_passes_would_not_fit_is_refused_by_their_measured_peak(tmp_path):
    # A grid whose float32 array alone fits (4 bytes a voxel) but whose resampling would not
    # (the passes' measured 20 bytes a voxel): refused before the plan, naming the file, the
    # particles, the grid and the numbers, with nothing near the grid allocated.
    from volviz.core.particle_pipeline import ParticleSource, particle_steps
    from volviz.core.progress import run_steps

    have = memory_budget.available_memory_bytes()
    n = math.ceil((1.2 * have / memory_budget.SPH_BYTES_PER_VOXEL) ** (1 / 3))
    assert 4 * n**3 < have  # the array alone would fit
    path = _write_csv(tmp_path / "snap.csv", n=300)
    source = ParticleSource(str(path))
    steps = particle_steps(source, resolution=n, bounds=((0.0, -3.0, 0.0), (1.0, -2.0, 1.0)))
    peak, message = _peak_traced(lambda: run_steps(steps))
    assert peak < 16 << 20  # the particles and their neighbour search, not the grid
    assert "snap.csv" in message and "resampling 300 particles" in message and f"({n}, {n}, {n})" in message


PEAK_CASES = {  # file kind: (write it, the model's dtype, compressed, scaled)
    "float64 .nii.gz": ("nii.gz", "float64", True, False),
    "uint8 .nii": ("nii", "uint8", False, False),
    "scaled int16 .nii.gz": ("scaled", "int16", True, True),
    "float64 gzip NRRD": ("nrrd", "float64", True, False),
    "float32 gzip NRRD": ("nrrd", "float32", True, False),
    "float64 .npy": ("npy", "float64", False, False),
}


def _write_peak_case(folder, kind: str, dtype: str):
    import nibabel as nib
    import nrrd
    import numpy as np

    data = (np.random.default_rng(0).random((48, 48, 48)) * 100).astype(dtype)
    if kind in ("nii.gz", "nii", "scaled"):
        image = nib.Nifti1Image(data, np.eye(4))
        if kind == "scaled":
            image.header.set_slope_inter(0.5, 1.0)
        path = folder / f"a.{'nii.gz' if kind != 'nii' else 'nii'}"
        nib.save(image, path)
    elif kind == "nrrd":
        path = folder / "a.nrrd"
        nrrd.write(str(path), data, {"encoding": "gzip"})
    else:
        path = folder / "a.npy"
        np.save(path, data)
    return path, data.size


@pytest.mark.parametrize("case", PEAK_CASES)
def test_the_allocation_check_bounds_what_a_read_peaks_at(tmp_path, case):
    # The check counted 4 bytes a voxel; a float64 .nii.gz read peaks at about 25 (the
    # compressed stream, the array made of it, float64 temporaries, the float32 volume).
    # Measured by tracemalloc (numpy reports its buffers to it): the model is at or above
    # every read, and within 3x of it (it must not refuse what fits by far).
    from volviz.core.readers.input_checks import read_peak_bytes

    kind, dtype, compressed, scaled = PEAK_CASES[case]
    path, voxels = _write_peak_case(tmp_path, kind, dtype)
    tracemalloc.start()
    read_grid(path)
    peak = tracemalloc.get_traced_memory()[1] / voxels
    tracemalloc.stop()
    model = read_peak_bytes(dtype, compressed=compressed, scaled=scaled)
    assert peak <= model <= 3 * peak + 13, (peak, model)


def test_a_header_whose_read_would_not_fit_is_refused_by_that_peak(tmp_path):
    # A float64 .nii.gz header claiming N^3 voxels that fit at 4 bytes a voxel (what the
    # check counted) but whose read would peak past the memory available: refused naming
    # the bytes a voxel, before anything is read.
    import gzip
    import io

    import nibabel as nib
    import numpy as np

    edge = math.ceil((memory_budget.available_memory_bytes() / 8) ** (1 / 3))  # 4 bytes a voxel: half of it
    header = nib.Nifti1Header()
    header.set_data_shape((edge, edge, edge))
    header.set_data_dtype(np.float64)
    header.set_data_offset(352)
    buffer = io.BytesIO()
    header.write_to(buffer)
    path = tmp_path / "claims.nii.gz"
    with gzip.open(path, "wb") as handle:
        handle.write(buffer.getvalue().ljust(352, b"\0") + bytes(64))
    tracemalloc.start()
    with pytest.raises(VolVizError, match=r"claims\.nii\.gz.*reading .* of float64 \(37 bytes a voxel\)"):
        read_grid(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 1 << 24


# Reads measured in a child process (tests/read_peak_worker.py): the growth of its peak
# resident size, which counts what C++ libraries (VTK, tifffile's codecs) allocate beside
# numpy. Each case is written small (the warm-up read) and at READ_SHAPE.
READ_SHAPE = (96, 88, 80)
READER_CASES = (
    "uint16 TIFF",
    "uint16 zlib TIFF",
    "RGB TIFF",
    "8-bit PNG slices",
    "float32 MRC",
    "int8 MRC",
    "int16 DICOM series",
    "uint16 OME-Zarr, 2 channels",
    "uint16 OME-Zarr, 2 channels, 240-voxel chunks",
    "float64 .vti",
    "float32 zlib .vti",
    "3-component float32 .vti",
    "float64 binary legacy .vtk",
)


def _write_reader_case(folder, case: str, shape):
    import mrcfile
    import tifffile
    from PIL import Image

    folder.mkdir(parents=True)
    values = np.random.default_rng(1).random(shape) * 200  # [x, y, z]
    stack = np.ascontiguousarray(values.transpose(2, 1, 0))  # [z, y, x]
    if case.endswith("TIFF"):
        path = folder / "a.tif"
        if case == "RGB TIFF":
            rgb = np.stack([stack, stack / 2, stack / 3], axis=-1).astype(np.uint8)
            tifffile.imwrite(path, rgb, photometric="rgb")
        else:
            compression = "zlib" if "zlib" in case else None
            tifffile.imwrite(path, stack.astype(np.uint16), compression=compression, photometric="minisblack")
        return path
    if case == "8-bit PNG slices":
        for k, plane in enumerate(stack.astype(np.uint8)):
            Image.fromarray(plane, mode="L").save(folder / f"slice_{k:03d}.png")
        return folder / "slice_000.png"
    if case.endswith("MRC"):
        with mrcfile.new(folder / "a.mrc") as mrc:
            mrc.set_data(stack.astype(np.float32 if case.startswith("float32") else np.int8))
        return folder / "a.mrc"
    if case == "int16 DICOM series":
        from test_readers_formats import dicom_slices, write_dicom_series

        positions = [(0.0, 0.0, float(k)) for k in range(shape[2])]
        write_dicom_series(folder, dicom_slices(values.astype(np.int16), positions), intercept=-1024.0)
        return folder
    if "OME-Zarr" in case:
        from test_ome_zarr import write_ngff_04

        image = stack.astype(np.uint16)[None, None]
        # As microscopes' writers store them, or tiny (zarr holds a few kB more a chunk).
        chunks = (1, 1, 3, 8, 10) if "240-voxel" in case else (1, 1, 32, 32, 32)
        return write_ngff_04(folder / "a.zarr", np.concatenate([image, image], axis=1), chunks)
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonDataModel import vtkImageData
    from vtkmodules.vtkIOLegacy import vtkStructuredPointsWriter
    from vtkmodules.vtkIOXML import vtkXMLImageDataWriter

    image = vtkImageData()
    image.SetDimensions(*shape)
    flat = values.ravel(order="F").astype(np.float32 if "float32" in case else np.float64)
    if case.startswith("3-component"):
        flat = np.stack([flat, flat, flat], axis=1)
    array = numpy_to_vtk(np.ascontiguousarray(flat), deep=True)
    array.SetName("f")
    image.GetPointData().SetScalars(array)
    if case.endswith(".vti"):
        writer, path = vtkXMLImageDataWriter(), folder / "a.vti"
        writer.SetCompressorTypeToZLib() if "zlib" in case else writer.SetCompressorTypeToNone()
    else:
        writer, path = vtkStructuredPointsWriter(), folder / "a.vtk"
        writer.SetFileTypeToBinary()
    writer.SetFileName(str(path))
    writer.SetInputData(image)
    assert writer.Write() == 1
    return path


@pytest.mark.parametrize("case", READER_CASES)
def test_each_readers_allocation_check_bounds_what_its_read_peaks_at(tmp_path, monkeypatch, case):
    # The check counted 4 bytes a voxel for these readers: a float64 .vti read peaks at about
    # 27 (VTK's array, numpy's copy, the float32 volume). With the memory available set just
    # under the measured peak, the reader refuses by its allocation check; at three times
    # the peak (plus 13 bytes a voxel) it reads: the check is at or above what the read
    # takes, and not far above it.
    from fuzz_worker import ROOT

    warm = _write_reader_case(tmp_path / "warm", case, (12, 10, 8))
    big = _write_reader_case(tmp_path / "big", case, READ_SHAPE)
    worker = ROOT / "tests" / "read_peak_worker.py"
    done = subprocess.run([sys.executable, str(worker), str(warm), str(big)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    measured = json.loads(done.stdout.strip().splitlines()[-1])
    peak = max(measured["rss"], measured["traced"])
    voxels = int(np.prod(READ_SHAPE)) * (2 if "2 channels" in case else 1)
    monkeypatch.setattr(memory_budget, "available_memory_bytes", lambda: int(0.98 * peak))
    with pytest.raises(VolVizError, match="GiB of memory"):
        read_grid(big)
    monkeypatch.setattr(memory_budget, "available_memory_bytes", lambda: 3 * peak + 13 * voxels)
    assert len(read_grid(big)) == measured["volumes"]
