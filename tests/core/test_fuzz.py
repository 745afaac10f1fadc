"""Hostile input: a bounded fuzz run over every reader (seed files written by each
format's own library, mutated; each case in a child process with a memory limit and a
timeout) must end clean or in a VolVizError, and each class of failure the fuzzing found
has a hand-made file here, seen failing before its fix."""

import re
import shutil
import struct
import sys
from pathlib import Path

import fuzz_inputs
import numpy as np
import pytest

from volviz.core.errors import VolVizError
from volviz.core.fe_files import read_fe_mesh
from volviz.core.particle_readers import read_particles
from volviz.core.readers import read_grid

PER_SEED = 24  # about 1,600 cases (60 seeds), some 15 s; scripts/fuzz.py --all runs every one (47,000)


def test_a_bounded_fuzz_run_ends_clean_or_refused(tmp_path, capsys):
    results = fuzz_inputs.run_cases(fuzz_inputs.cases(tmp_path, PER_SEED, seed=11))
    with capsys.disabled():
        print(f"\nfuzz run: {len(results)} cases\n{fuzz_inputs.summary(results)}", file=sys.stderr)
    assert len(results) > 1000
    wanted = {"ply.faces", "vtp", "dcm.multiframe", "ome_zarr.v3", "mrc", "mgz", "minc2", "exodus"}
    wanted |= {"vdb"} if fuzz_inputs.bpy_importable() else set()
    assert wanted <= {case.fmt for case, _ in results}
    failed = fuzz_inputs.failures(results)
    assert not failed, "\n".join(f"{c.fmt} [{c.mutation}] {c.path}: {r}" for c, r in failed[:20])
    # Every refusal names the file (or, for a DICOM series, its folder).
    unnamed = [
        (case.path, result["detail"])
        for case, result in results
        if result["outcome"] == "refused" and str(Path(case.path).parent) not in result["detail"]
    ]
    assert not unnamed, unnamed[:5]


def test_the_harness_sees_a_traceback_a_crash_and_a_hang(tmp_path):
    """The harness itself must be able to fail: its worker, given cases that raise, die and
    stall (through a test hook), reports each as the failure it is."""
    worker = fuzz_inputs.Worker()
    try:
        for hook, outcome in (("raise", "traceback"), ("exit", "crash"), ("sleep", "hang"), ("allocate", "memory")):
            case = fuzz_inputs.Case("hook", "hook:" + hook, hook, str(tmp_path))
            assert worker.run(case, timeout=3.0)["outcome"] == outcome, hook
    finally:
        worker.stop()


def test_the_harness_sees_a_lie():
    # A truncation (or a NaN in a header) that reads clean must read as its seed does; a count
    # or placement changed must keep the seed's values. Otherwise the case lied.
    seed = {"outcome": "clean", "detail": "seed", "digest": "a", "values": "v"}
    moved = {"outcome": "clean", "detail": "moved", "digest": "b", "values": "v"}
    other = {"outcome": "clean", "detail": "other", "digest": "c", "values": "w"}
    case = fuzz_inputs.Case
    results = fuzz_inputs.judge(
        [
            (case("npy", "grid", fuzz_inputs.AS_WRITTEN, "s"), seed),
            (case("npy", "grid", "truncated", "t", oracle="same"), moved),
            (case("npy", "grid", "spacing", "u", oracle="same-values"), moved),
            (case("npy", "grid", "dims", "v", oracle="same-values"), other),
            (case("npy", "grid", "flipped", "w", oracle="any"), other),
        ]
    )
    assert [r["outcome"] for _, r in results] == ["clean", "lied", "clean", "lied", "clean"]


# -- each class, by hand ---------------------------------------------------------------------------


def _npz_with_compression_method(path, method: int):
    np.savez(path, density=np.ones((3, 3, 3), np.float32))
    data = bytearray(path.read_bytes())
    at = data.find(b"PK\x03\x04")
    data[at + 8 : at + 10] = struct.pack("<H", method)  # the local header's compression method
    central = data.find(b"PK\x01\x02")
    data[central + 10 : central + 12] = struct.pack("<H", method)
    path.write_bytes(bytes(data))


def test_a_library_error_of_any_class_is_a_volviz_error_naming_the_file(tmp_path):
    # zipfile raises NotImplementedError for an unknown compression method; numpy a
    # tokenize.TokenError for a header that is not Python literal syntax.
    _npz_with_compression_method(tmp_path / "odd.npz", 77)
    with pytest.raises(VolVizError, match="NumPy.*(NotImplementedError|compression)") as err:
        read_grid(tmp_path / "odd.npz")
    assert str(tmp_path / "odd.npz") in str(err.value)
    np.save(tmp_path / "g.npy", np.ones((3, 3, 3), np.float32))
    data = bytearray((tmp_path / "g.npy").read_bytes())
    data[data.find(b"'descr'") + 1] = ord("\x01")  # a non-printable character in the header dict
    (tmp_path / "g.npy").write_bytes(bytes(data))
    with pytest.raises(VolVizError) as err:
        read_grid(tmp_path / "g.npy")
    assert str(tmp_path / "g.npy") in str(err.value)
    _npz_with_compression_method(tmp_path / "p.npz", 77)
    with pytest.raises(VolVizError, match="p.npz"):
        read_particles(tmp_path / "p.npz")


def test_an_unknown_dicom_value_representation_is_refused(tmp_path):
    from pydicom.data import get_testdata_file

    folder = tmp_path / "d"
    folder.mkdir()
    data = bytearray(open(get_testdata_file("CT_small.dcm"), "rb").read())
    at = data.find(b"\x08\x00\x05\x00CS")  # (0008,0005) SpecificCharacterSet, VR "CS"
    data[at + 4 : at + 6] = b"C|"
    (folder / "ct.dcm").write_bytes(bytes(data))
    with pytest.raises(VolVizError, match="ct.dcm"):
        read_grid(folder / "ct.dcm")


def test_a_npy_longer_than_its_header_says_is_refused(tmp_path):
    np.save(tmp_path / "g.npy", np.ones((3, 3, 3), np.float32))
    with open(tmp_path / "g.npy", "ab") as handle:
        handle.write(b"\x00" * 12)
    with pytest.raises(VolVizError, match="12 bytes follow"):
        read_grid(tmp_path / "g.npy")


def test_a_cut_binary_legacy_vtk_file_is_refused_not_zero_filled(tmp_path):
    vtk = pytest.importorskip("vtk")
    from vtk.util import numpy_support

    image = vtk.vtkImageData()
    image.SetDimensions(4, 4, 4)
    array = numpy_support.numpy_to_vtk(np.arange(64, dtype=np.float32) + 1.0, deep=True)
    array.SetName("density")
    image.GetPointData().SetScalars(array)
    writer = vtk.vtkStructuredPointsWriter()
    writer.SetFileName(str(tmp_path / "g.vtk"))
    writer.SetInputData(image)
    writer.SetFileTypeToBinary()
    writer.Write()
    data = (tmp_path / "g.vtk").read_bytes()
    (volume,) = read_grid(tmp_path / "g.vtk")
    assert volume.data.min() == 1.0  # the whole file reads
    (tmp_path / "g.vtk").write_bytes(data[: len(data) - 80])  # the last 20 floats gone
    with pytest.raises(VolVizError, match="before its binary data does"):
        read_grid(tmp_path / "g.vtk")


def test_a_dicom_file_cut_inside_its_pixel_data_is_refused(tmp_path):
    import pydicom
    from pydicom.data import get_testdata_file

    folder = tmp_path / "d"
    folder.mkdir()
    dataset = pydicom.dcmread(get_testdata_file("MR_small.dcm"))
    del dataset[0xFFFCFFFC]  # its trailing padding: the pixel data ends the file
    dataset.save_as(folder / "mr.dcm")
    assert read_grid(folder / "mr.dcm")[0].shape == (64, 64, 1)
    data = (folder / "mr.dcm").read_bytes()
    (folder / "mr.dcm").write_bytes(data[:-100])  # the last 50 pixels gone
    with pytest.raises(VolVizError, match="cut short"):
        read_grid(folder / "mr.dcm")


def test_folders_given_as_particle_or_mesh_files_are_refused(tmp_path):
    (tmp_path / "p.csv").mkdir()
    with pytest.raises(VolVizError, match="is a folder"):
        read_particles(tmp_path / "p.csv")
    (tmp_path / "m.vtu").mkdir()
    with pytest.raises(VolVizError, match="is a folder"):
        read_fe_mesh(tmp_path / "m.vtu")


def test_the_long_run_script_prints_counts_per_format(tmp_path):
    import subprocess

    script = fuzz_inputs.HERE.parent / "scripts" / "fuzz.py"
    done = subprocess.run(
        [sys.executable, str(script), "--per-seed", "3", "--only", "npy,csv"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "| npy |" in done.stdout and "| csv |" in done.stdout and "cases in" in done.stdout


@pytest.fixture(autouse=True)
def _no_stray_files():
    yield
    shutil.rmtree("/tmp/volviz-fuzz-never", ignore_errors=True)


def test_absurd_particle_coordinates_and_smoothing_lengths_are_refused(tmp_path):
    rows = "x,y,z,h,m\n0,0,0,0.1,1\n1e308,0,0,0.1,1\n"
    (tmp_path / "p.csv").write_text(rows)
    with pytest.raises(VolVizError, match=r"position of particle 1.*beyond 1e\+30"):
        read_particles(tmp_path / "p.csv")
    (tmp_path / "h.csv").write_text("x,y,z,h,m\n0,0,0,1e31,1\n1,0,0,0.1,1\n")
    with pytest.raises(VolVizError, match="smoothing length of particle 0"):
        read_particles(tmp_path / "h.csv")


def test_an_hdf5_property_of_another_length_is_refused_not_dropped(tmp_path):
    import h5py

    with h5py.File(tmp_path / "s.hdf5", "w") as f:
        f.create_group("Header").attrs["NumPart_ThisFile"] = np.array([10, 0, 0, 0, 0, 0])
        gas = f.create_group("PartType0")
        gas["Coordinates"] = np.random.default_rng(1).random((10, 3))
        gas["SmoothingLength"] = np.full(10, 0.1)
        gas["Masses"] = np.ones(9)  # one short
    with pytest.raises(VolVizError, match="'Masses' holds 9 values for 10 particles"):
        read_particles(tmp_path / "s.hdf5")


def test_fe_fields_of_another_length_and_short_cells_are_refused():
    import meshio

    from volviz.core.fe_mesh import mesh_from_meshio

    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=np.float64)
    tetra = [("tetra", np.array([[0, 1, 2, 3], [1, 2, 3, 4]]))]
    short = meshio.Mesh(points, tetra)
    short.cell_data = {"p": [np.ones(3)]}  # as a reader may hand it over (meshio's constructor checks)
    with pytest.raises(VolVizError, match="3 values for the 2 cells of block 0"):
        mesh_from_meshio(short, "m.vtu")
    short = meshio.Mesh(points, tetra)
    short.point_data = {"t": np.ones(4)}
    with pytest.raises(VolVizError, match="4 values for 5 points"):
        mesh_from_meshio(short, "m.vtu")
    with pytest.raises(VolVizError, match="3 nodes per cell where a tetra has 4"):
        mesh_from_meshio(meshio.Mesh(points, [("tetra", np.array([[0, 1, 2], [1, 2, 3]]))]), "m.vtu")
    assert mesh_from_meshio(meshio.Mesh(points, tetra, cell_data={"p": [np.ones(2)]}), "m.vtu").cell_count == 2


XML_POKES = {
    "vti": [
        "NumberOfComponents huge",
        "NumberOfComponents negative",
        "type String",
        "piece smaller than the whole extent",
    ],
    "vtp": ["NumberOfComponents huge", "NumberOfComponents negative", "type String", "NumberOfPoints huge"],
}


@pytest.mark.parametrize("fmt, mutation", [(f, m) for f, pokes in XML_POKES.items() for m in pokes])
def test_vtk_xml_attributes_vtk_crashed_on_are_refused(tmp_path, fmt, mutation):
    # VTK's XML readers aborted the process on NumberOfComponents 1e9 or -3 (std::bad_alloc),
    # segfaulted on a String type where numbers are read, and left a smaller piece's rest
    # uninitialised (8.6e27 among the values): the header is checked in Python first. Each
    # read runs in the harness's child process, so a crash shows as one.
    kind, seed = fuzz_inputs.seed_files(tmp_path / "seeds", {fmt})[fmt]
    poked = dict(fuzz_inputs._xml_attribute_pokes(Path(seed).read_bytes()))[mutation]
    target = tmp_path / f"poked.{fmt}"
    target.write_bytes(poked)
    worker = fuzz_inputs.Worker()
    try:
        result = worker.run(fuzz_inputs.Case(fmt, kind, mutation, str(target)), timeout=60.0)
    finally:
        worker.stop()
    assert result["outcome"] == "refused", result
    assert f"poked.{fmt}" in result["detail"]


def _snapshot(path, **extra):
    """A small SWIFT-like snapshot (PartType0 with coordinates, masses, smoothing lengths);
    ``extra(group)`` adds to it."""
    import h5py

    rng = np.random.default_rng(0)
    with h5py.File(path, "w") as f:
        group = f.create_group("PartType0")
        group["Coordinates"] = rng.random((20, 3))
        group["SmoothingLengths"] = np.full(20, 0.2)
        for make in extra.values():
            make(f, group)
        if "Masses" not in group:
            group["Masses"] = np.full(20, 0.05)
    return path


def test_hdf5_links_and_storage_outside_the_files_folder_are_refused(tmp_path):
    # h5py follows an external link, external storage and a virtual dataset's source to any
    # file: each must be a regular file in the snapshot's folder (or below), as a detached
    # header's data file must.
    import h5py

    outside = tmp_path / "elsewhere"
    outside.mkdir()
    other = _snapshot(outside / "other.hdf5")
    (outside / "raw.bin").write_bytes(np.full(20, 0.05).tobytes())
    inside = tmp_path / "data"
    inside.mkdir()
    shutil.copy(other, inside / "other.hdf5")
    shutil.copy(outside / "raw.bin", inside / "raw.bin")

    def external_link(target):
        return lambda f, g: g.__setitem__("Masses", h5py.ExternalLink(str(target), "/PartType0/Masses"))

    def external_storage(target):
        return lambda f, g: g.create_dataset("Masses", shape=(20,), dtype="<f8", external=[(str(target), 0, 160)])

    def virtual(target):
        def make(f, g):
            layout = h5py.VirtualLayout(shape=(20,), dtype="<f8")
            layout[:] = h5py.VirtualSource(str(target), "/PartType0/Masses", shape=(20,))
            g.create_virtual_dataset("Masses", layout)

        return make

    for kind, make, good, bad in (
        ("external link", external_link, "other.hdf5", "../elsewhere/other.hdf5"),
        ("external storage", external_storage, "raw.bin", "../elsewhere/raw.bin"),
        ("virtual dataset", virtual, "other.hdf5", str(outside / "other.hdf5")),
    ):
        read = read_particles(_snapshot(inside / f"good {kind}.hdf5", Masses=make(good)))
        np.testing.assert_array_equal(read.masses, np.full(20, 0.05))  # inside the folder: read
        with pytest.raises(VolVizError, match=f"{kind}.*'?Masses'?.*outside the folder of bad {kind}.hdf5"):
            read_particles(_snapshot(inside / f"bad {kind}.hdf5", Masses=make(bad)))


def test_an_hdf5_dataset_declared_but_never_written_is_refused_before_reading(tmp_path):
    # A dataset declared at 10^10 values with no data: h5py would allocate its fill value
    # (80 GB) before anything says it is missing; a small one would read as zeros.
    import tracemalloc

    huge = _snapshot(
        tmp_path / "huge.hdf5",
        Masses=lambda f, g: g.create_dataset("Masses", shape=(10**10,), dtype="<f8", chunks=(1 << 20,)),
    )
    tracemalloc.start()
    with pytest.raises(VolVizError, match=r"huge\.hdf5.*Masses.*past half the memory"):
        read_particles(huge)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 1 << 24
    empty = _snapshot(tmp_path / "empty.hdf5", Masses=lambda f, g: g.create_dataset("Masses", shape=(20,), dtype="<f8"))
    with pytest.raises(VolVizError, match=r"empty\.hdf5.*Masses.*holds none \(never written\)"):
        read_particles(empty)


def _tiff_with_strip(path, stream: bytes) -> None:
    """An 8 x 8 x 8 uint8 zlib TIFF whose first page's one strip is ``stream``."""
    import struct

    import tifffile

    tifffile.imwrite(path, np.ones((8, 8, 8), np.uint8), compression="zlib", photometric="minisblack")
    with tifffile.TiffFile(path) as tif:
        tags = tif.pages[0].tags
        offset_at, count_at = tags["StripOffsets"].valueoffset, tags["StripByteCounts"].valueoffset
        kinds = tuple("<H" if tags[tag].dtype == 3 else "<I" for tag in ("StripOffsets", "StripByteCounts"))
    data = bytearray(path.read_bytes())
    struct.pack_into(kinds[0], data, offset_at, len(data))
    struct.pack_into(kinds[1], data, count_at, len(stream))
    path.write_bytes(bytes(data + stream))


def test_a_tiff_strip_that_inflates_past_its_page_is_refused_without_inflating_it(tmp_path):
    # A 64 kB zlib stream of 64 MB of zeros as the strip of an 8 x 8 page (64 bytes): tifffile's
    # own zlib inflated all of it and kept the first 64 bytes. Decoded by imagecodecs into the
    # page's size, it is refused with a peak far below the 64 MB.
    import tracemalloc
    import zlib

    _tiff_with_strip(tmp_path / "fine.tif", zlib.compress(bytes(64)))
    assert read_grid(tmp_path / "fine.tif")[0].data.shape == (8, 8, 8)  # the surgery itself reads
    _tiff_with_strip(tmp_path / "bomb.tif", zlib.compress(bytes(64 << 20), 9))
    tracemalloc.start()
    try:
        with pytest.raises(VolVizError, match="does not decode to its pages' size") as err:
            read_grid(tmp_path / "bomb.tif")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert "bomb.tif" in str(err.value) and "DEFLATE" in str(err.value)
    assert peak < 8 << 20


@pytest.mark.parametrize("compression", ["lzw", "zstd", "lzma", "packbits"])
def test_tiffs_compressed_as_microscopes_write_them_read_bit_for_bit(tmp_path, compression):
    # LZW (ImageJ, many vendors' exports), ZSTD, LZMA and PackBits stacks, written by
    # tifffile with imagecodecs, read as the uncompressed stack does.
    import tifffile

    stack = (np.random.default_rng(2).random((6, 7, 9)) * 4000).astype(np.uint16)
    tifffile.imwrite(tmp_path / "plain.tif", stack, photometric="minisblack")
    tifffile.imwrite(tmp_path / "packed.tif", stack, compression=compression, photometric="minisblack")
    (plain,), (packed,) = read_grid(tmp_path / "plain.tif"), read_grid(tmp_path / "packed.tif")
    np.testing.assert_array_equal(packed.data, plain.data)
    assert packed.data.max() == stack.max()


def test_a_nifti_whose_header_extensions_would_fill_memory_is_refused_by_its_header(tmp_path):
    # A 1.4 MB .nii.gz whose vox_offset says its extensions take 300 MiB (one extension of
    # that size, zeros that gzip to almost nothing): nibabel reads them all into memory
    # (570 MB for 512 MiB, measured). Refused from the header's vox_offset, before it.
    import gzip
    import struct
    import tracemalloc

    import nibabel

    nibabel.save(nibabel.Nifti1Image(np.ones((4, 4, 4), np.float32), np.eye(4)), tmp_path / "a.nii")
    header = bytearray((tmp_path / "a.nii").read_bytes()[:352])
    size = 300 << 20
    struct.pack_into("<f", header, 108, float(size + 360))
    header[348:352] = b"\x01\x00\x00\x00"  # an extension follows
    with gzip.open(tmp_path / "ext.nii.gz", "wb", compresslevel=1) as stream:
        stream.write(bytes(header) + struct.pack("<ii", size + 8, 4))
        for _ in range(size >> 24):
            stream.write(bytes(1 << 24))
        stream.write(np.ones(64, np.float32).tobytes())
    tracemalloc.start()
    try:
        with pytest.raises(VolVizError, match="vox_offset .* past 256 MiB of header extensions") as err:
            read_grid(tmp_path / "ext.nii.gz")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert "ext.nii.gz" in str(err.value) and peak < 8 << 20


# -- what the widened harness found, each by hand -----------------------------------------


def test_a_cut_file_in_a_dicom_series_folder_is_refused_not_left_out(tmp_path):
    # A slice cut inside its header no longer parsed as DICOM and the series was read without
    # it: two slices 4 mm apart, evenly spaced, so nothing looked wrong.
    import pydicom
    from pydicom.data import get_testdata_file
    from pydicom.uid import generate_uid

    uid = generate_uid()
    for k in range(3):
        dataset = pydicom.dcmread(get_testdata_file("MR_small.dcm"))
        dataset.SeriesInstanceUID, dataset.SOPInstanceUID = uid, generate_uid()
        dataset.file_meta.MediaStorageSOPInstanceUID = dataset.SOPInstanceUID
        dataset.ImagePositionPatient = [0.0, 0.0, 2.0 * k]
        dataset.save_as(tmp_path / f"mr{k}.dcm")
    assert read_grid(tmp_path / "mr0.dcm")[0].shape == (64, 64, 3)
    whole = (tmp_path / "mr1.dcm").read_bytes()
    for cut in (0, 100, 214, 990, 1120):  # 1120: inside its SeriesInstanceUID (another series, cut short)
        (tmp_path / "mr1.dcm").write_bytes(whole[:cut])
        with pytest.raises(VolVizError, match=r"mr1\.dcm.*not a readable DICOM file"):
            read_grid(tmp_path / "mr0.dcm")
    (tmp_path / "mr1.dcm").unlink()
    (tmp_path / "notes.txt").write_text("not DICOM, and not named so: left out")
    assert read_grid(tmp_path / "mr0.dcm")[0].shape == (64, 64, 2)


def test_an_mgh_whose_dimensions_do_not_match_its_data_is_refused(tmp_path):
    # One fewer along x (or a uint8 type for float32 data): nibabel read that much and took
    # the rest of the voxels for the scan parameters and tags that may follow them.
    import nibabel

    nibabel.save(nibabel.MGHImage(np.ones((6, 5, 4), np.float32), np.eye(4)), tmp_path / "g.mgh")
    data = bytearray((tmp_path / "g.mgh").read_bytes())
    for offset, fmt, value in ((4, ">i4", 5), (20, ">i4", 0)):  # dims[0]; type (0: uint8)
        poked = bytearray(data)
        poked[offset : offset + 4] = np.array([value], dtype=fmt).tobytes()
        (tmp_path / "bad.mgh").write_bytes(bytes(poked))
        with pytest.raises(VolVizError, match=r"bad\.mgh.*after its voxels"):
            read_grid(tmp_path / "bad.mgh")


def test_an_mrc_map_longer_than_its_header_says_is_refused(tmp_path):
    # NX one fewer, or MODE 0 (int8) for float32 data: mrcfile read what the header described.
    import mrcfile

    with mrcfile.new(tmp_path / "m.mrc") as mrc:
        mrc.set_data(np.ones((4, 5, 6), np.float32))
    data = bytearray((tmp_path / "m.mrc").read_bytes())
    for offset, value in ((0, 5), (12, 0)):
        poked = bytearray(data)
        struct.pack_into("<i", poked, offset, value)
        (tmp_path / "bad.mrc").write_bytes(bytes(poked))
        with pytest.raises(VolVizError, match=r"bad\.mrc.*holds \d+ bytes.*header says \d+"):
            read_grid(tmp_path / "bad.mrc")


def test_an_infinite_nrrd_spacing_is_refused_and_nan_reads_as_unknown(tmp_path):
    # NRRD defines a NaN spacing as unknown (read as 1, as VolViz reads a missing one); an
    # infinite one it does not define, and it was read as 1 too.
    import nrrd

    nrrd.write(str(tmp_path / "g.nrrd"), np.ones((6, 5, 4), np.float32), {"encoding": "raw", "spacings": [0.5] * 3})
    text = (tmp_path / "g.nrrd").read_bytes()
    (tmp_path / "nan.nrrd").write_bytes(re.sub(rb"spacings: [^\n]*", b"spacings: nan 0.5 0.5", text))
    assert read_grid(tmp_path / "nan.nrrd")[0].voxel_size[0] == 1.0
    (tmp_path / "inf.nrrd").write_bytes(re.sub(rb"spacings: [^\n]*", b"spacings: inf 0.5 0.5", text))
    with pytest.raises(VolVizError, match=r"inf\.nrrd.*spacings.*inf"):
        read_grid(tmp_path / "inf.nrrd")


def _tiff_tag(path, tag: str):
    import tifffile

    with tifffile.TiffFile(path) as tif:
        entry = tif.pages[0].tags[tag]
        return entry.valueoffset, {3: "<H", 4: "<I"}[int(entry.dtype)], int(np.atleast_1d(entry.value)[0])


@pytest.mark.parametrize("compression", [None, "zlib", "lzw"])
def test_tiff_strips_over_the_header_or_each_other_are_refused(tmp_path, compression):
    # StripOffsets 0 read the TIFF header as pixels; one byte on, the first page's strip ran
    # into the second's (tifffile reads a contiguous stack from the first offset on).
    import tifffile

    stack = (np.arange(120, dtype=np.uint16).reshape(4, 5, 6) + 1).astype(np.uint16)
    tifffile.imwrite(tmp_path / "g.tif", stack, photometric="minisblack", compression=compression)
    at, fmt, offset = _tiff_tag(tmp_path / "g.tif", "StripOffsets")
    for value in (0, 3, offset + 1) if compression is None else (0,):
        data = bytearray((tmp_path / "g.tif").read_bytes())
        struct.pack_into(fmt, data, at, value)
        (tmp_path / "bad.tif").write_bytes(bytes(data))
        with pytest.raises(VolVizError, match=r"bad\.tif.*strip 0 .*overlaps"):
            read_grid(tmp_path / "bad.tif")


def test_tiff_ccitt_compression_of_16_bit_pages_is_refused(tmp_path):
    import tifffile

    stack = (np.arange(120, dtype=np.uint16).reshape(4, 5, 6) + 1).astype(np.uint16)
    tifffile.imwrite(tmp_path / "g.tif", stack, photometric="minisblack")
    at, fmt, _ = _tiff_tag(tmp_path / "g.tif", "Compression")
    for value in (2, 3, 4):
        data = bytearray((tmp_path / "g.tif").read_bytes())
        struct.pack_into(fmt, data, at, value)
        (tmp_path / "bad.tif").write_bytes(bytes(data))
        with pytest.raises(VolVizError, match=r"bad\.tif.*Compression .* 1-bit"):
            read_grid(tmp_path / "bad.tif")


def test_vtk_xml_appended_arrays_sharing_a_block_are_refused(tmp_path):
    # The second array's offset set to the first's: both read the masses, as smoothing lengths too.
    kind, seed = fuzz_inputs.seed_files(tmp_path / "seeds", {"vtp"})["vtp"]
    data = Path(seed).read_bytes()
    offsets = re.findall(rb'offset="(\d+)"', data)
    poked = data.replace(b'offset="' + offsets[1] + b'"', b'offset="' + offsets[0] + b'"', 1)
    (tmp_path / "shared.vtp").write_bytes(poked)
    with pytest.raises(VolVizError, match=r"shared\.vtp.*'h'.*overlaps.*'mass'"):
        read_particles(tmp_path / "shared.vtp")


def test_an_ome_zarr_chunk_cut_short_is_refused(tmp_path):
    # A Blosc chunk missing its last bytes decoded to other values (Blosc read past its end).
    import zarr

    from volviz.core.readers import read_grid as read

    data = np.arange(120, dtype=np.float32).reshape(4, 5, 6)
    root = zarr.open_group(str(tmp_path / "i.zarr"), mode="w", zarr_format=2)
    root.create_array("0", shape=data.shape, chunks=(2, 5, 6), dtype=data.dtype)[:] = data
    axes = [{"name": n, "type": "space"} for n in "zyx"]
    transform = [{"type": "scale", "scale": [1.0, 1.0, 1.0]}]
    root.attrs["multiscales"] = [
        {"version": "0.4", "axes": axes, "datasets": [{"path": "0", "coordinateTransformations": transform}]}
    ]
    assert read(tmp_path / "i.zarr")[0].data.max() == 119.0
    chunk = tmp_path / "i.zarr" / "0" / "1.0.0"
    chunk.write_bytes(chunk.read_bytes()[:-3])
    with pytest.raises(VolVizError, match=r"i\.zarr.*chunk 0/1\.0\.0 .*holds \d+ bytes.*Blosc header says \d+"):
        read(tmp_path / "i.zarr")


def test_a_gmsh_file_cut_between_or_in_its_sections_is_refused(tmp_path):
    # Cut before $EndElements (or in the $NodeData line), meshio read the mesh without its fields.
    import meshio

    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=np.float64)
    mesh = meshio.Mesh(points, [("tetra", np.array([[0, 1, 2, 3], [1, 2, 3, 4]]))], point_data={"t": np.arange(5.0)})
    mesh.write(tmp_path / "m.msh", file_format="gmsh", binary=True)
    data = (tmp_path / "m.msh").read_bytes()
    assert read_fe_mesh(tmp_path / "m.msh").point_data
    for cut in (data.find(b"$EndElements"), data.find(b"$NodeData") + 9):
        (tmp_path / "cut.msh").write_bytes(data[:cut])
        with pytest.raises(VolVizError, match=r"cut\.msh.*\$(Elements|NodeData).* no \$End"):
            read_fe_mesh(tmp_path / "cut.msh")


def test_a_nastran_file_cut_after_begin_bulk_is_refused_not_waited_on(tmp_path):
    # meshio reads blank lines after BEGIN BULK until it finds a card: at the end of a cut
    # file, for ever. Read in the harness's child process, so a hang shows as one.
    import meshio

    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64)
    meshio.Mesh(points, [("tetra", np.array([[0, 1, 2, 3]]))]).write(tmp_path / "m.bdf", file_format="nastran")
    data = (tmp_path / "m.bdf").read_bytes()
    (tmp_path / "cut.bdf").write_bytes(data[: data.find(b"BEGIN BULK") + 11])
    worker = fuzz_inputs.Worker()
    try:
        result = worker.run(fuzz_inputs.Case("bdf", "fe", "by hand", str(tmp_path / "cut.bdf")), timeout=10.0)
    finally:
        worker.stop()
    assert result["outcome"] == "refused" and "ENDDATA" in result["detail"], result
