"""Grid files whose headers lie: each read as data that is not the file's (a fractional
size rounded down, a field the library ignores, pixels read past their strip or zero-filled)
and is refused now, naming the file, the field and the reason, with plain numbers. Every file
is written by the format's own library (pynrrd, nibabel, tifffile, Pillow, pydicom), then
edited by hand."""

import shutil
import struct
import zlib

import numpy as np
import pytest

from volviz.core.errors import VolVizError
from volviz.core.readers import read_grid

GRID = (np.arange(120, dtype=np.float32).reshape(6, 5, 4) / 10.0 + 0.5).astype(np.float32)


def _refused(path, match, **options):
    with pytest.raises(VolVizError, match=match) as err:
        read_grid(path, **options)
    text = str(err.value)
    assert str(path) in text or path.name in text, text
    assert "np." not in text, text  # numbers as numbers, never numpy reprs
    return text


@pytest.mark.parametrize("sizes", ["6.5 5 4", "6 5 4.0001", "6 5 4e0"])
def test_nrrd_sizes_that_are_not_whole_numbers_are_refused(tmp_path, sizes):
    import nrrd

    nrrd.write(str(tmp_path / "g.nrrd"), GRID, {"encoding": "raw"})
    data = (tmp_path / "g.nrrd").read_bytes()
    (tmp_path / "bad.nrrd").write_bytes(data.replace(b"sizes: 6 5 4", f"sizes: {sizes}".encode(), 1))
    _refused(tmp_path / "bad.nrrd", r"sizes.*whole numbers")


@pytest.mark.parametrize("shape", [(6.9, 5.2, 4.99), (6.0000001, 5, 4), ("6", "5", "4.5")])
def test_a_raw_shape_that_is_not_whole_numbers_is_refused(tmp_path, shape):
    GRID.ravel(order="F").tofile(tmp_path / "g.raw")
    assert read_grid(tmp_path / "g.raw", shape=(6, 5, 4), dtype="float32")[0].shape == (6, 5, 4)
    _refused(tmp_path / "g.raw", r"shape.*whole numbers", shape=shape, dtype="float32")


def _nifti(tmp_path) -> bytes:
    import nibabel

    nibabel.save(nibabel.Nifti1Image(GRID, np.diag([0.5, 0.5, 0.5, 1.0])), tmp_path / "g.nii")
    return (tmp_path / "g.nii").read_bytes()


@pytest.mark.parametrize(
    "field, offset, fmt, value, match",
    [
        ("bitpix", 72, "<h", 8, r"bitpix 8 .*datatype float32 \(32 bits\)"),
        ("bitpix", 72, "<h", 64, r"bitpix 64 .*float32"),
        ("scl_slope", 112, "<f", float("inf"), r"scl_slope inf"),
        ("scl_slope", 112, "<f", float("-inf"), r"scl_slope -inf"),
        ("sizeof_hdr", 0, "<i", 0, r"sizeof_hdr 0 .*348"),
    ],
)
def test_nifti_header_fields_that_nibabel_ignores_are_refused(tmp_path, field, offset, fmt, value, match):
    data = bytearray(_nifti(tmp_path))
    struct.pack_into(fmt, data, offset, value)
    (tmp_path / "bad.nii").write_bytes(bytes(data))
    text = _refused(tmp_path / "bad.nii", match)
    assert field in text


def test_nifti_scaling_that_nibabel_writes_for_none_still_reads(tmp_path):
    # NaN (nibabel's own "no scaling") and 0 (the NIfTI standard's) are not lies.
    data = bytearray(_nifti(tmp_path))
    for slope in (float("nan"), 0.0):
        struct.pack_into("<f", data, 112, slope)
        (tmp_path / "ok.nii").write_bytes(bytes(data))
        np.testing.assert_array_equal(read_grid(tmp_path / "ok.nii")[0].data, GRID)


def _tiff(path, compression=None) -> None:
    import tifffile

    stack = (np.arange(120, dtype=np.uint16).reshape(4, 5, 6) + 1).astype(np.uint16)
    tifffile.imwrite(path, stack, photometric="minisblack", compression=compression)


def _poke_tiff(source, target, tag: str, value: int) -> None:
    """``tag`` set to ``value`` on every page of ``source``, written to ``target``."""
    import tifffile

    data = bytearray(source.read_bytes())
    with tifffile.TiffFile(source) as tif:
        for page in tif.pages:
            entry = page.tags[tag]
            struct.pack_into({3: "<H", 4: "<I"}[int(entry.dtype)], data, entry.valueoffset, value)
    target.write_bytes(bytes(data))


@pytest.mark.parametrize("compression", [None, "zlib"])
@pytest.mark.parametrize(
    "tag, value, match",
    [
        ("BitsPerSample", 3, r"BitsPerSample 3"),
        ("BitsPerSample", 64, r"BitsPerSample 64|StripByteCounts"),
        ("SamplesPerPixel", 0, r"SamplesPerPixel 0"),
        ("StripByteCounts", 0, r"StripByteCounts"),
        ("StripByteCounts", 0xFFFFFFFF, r"StripByteCounts"),
        ("PhotometricInterpretation", 99, r"PhotometricInterpretation 99"),
    ],
)
def test_tiff_tags_that_lie_are_refused(tmp_path, compression, tag, value, match):
    _tiff(tmp_path / "g.tif", compression)
    assert read_grid(tmp_path / "g.tif")[0].data.max() == 120.0
    _poke_tiff(tmp_path / "g.tif", tmp_path / "bad.tif", tag, value)
    _refused(tmp_path / "bad.tif", match)


def _png_chunks(data: bytes):
    pos = 8
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        yield data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]
        pos += 12 + length


def test_a_png_slice_whose_pixel_stream_ends_early_is_refused(tmp_path):
    # A complete zlib stream of half the rows: Pillow decodes it and zero-fills the rest.
    from PIL import Image

    rng = np.random.default_rng(0)
    for k in range(3):
        Image.fromarray((rng.random((20, 30)) * 200 + 10).astype(np.uint8)).save(tmp_path / f"s_{k:03d}.png")
    assert read_grid(tmp_path / "s_000.png")[0].data.min() >= 10
    data = (tmp_path / "s_002.png").read_bytes()
    out = bytearray(data[:8])
    for kind, body in _png_chunks(data):
        if kind == b"IDAT":
            raw = zlib.decompress(body)
            body = zlib.compress(raw[: len(raw) // 2])
        out += struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
    (tmp_path / "s_002.png").write_bytes(bytes(out))
    text = _refused(tmp_path / "s_000.png", r"s_002\.png.*pixel data.*310 of the 620 bytes")
    assert "IDAT" in text


@pytest.mark.parametrize("name", ["CT_small.dcm", "MR_small.dcm", "rtdose.dcm"])
def test_a_dicom_pixel_data_length_past_the_file_is_refused(tmp_path, name):
    # pydicom reads what the file holds of a value whose length runs past its end.
    from pydicom.data import get_testdata_file

    folder = tmp_path / "d"
    folder.mkdir()
    data = bytearray(open(get_testdata_file(name), "rb").read())
    shutil.copy(get_testdata_file(name), folder / "x.dcm")
    read_grid(folder / "x.dcm")
    at = data.find(b"\xe0\x7f\x10\x00")
    explicit = data[at + 4 : at + 6] in (b"OW", b"OB")
    struct.pack_into("<I", data, at + (8 if explicit else 4), 0x7FFFFFF0)
    (folder / "x.dcm").write_bytes(bytes(data))
    _refused(folder / "x.dcm", r"PixelData.* 2147483632 bytes.*holds")
