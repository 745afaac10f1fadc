"""A folder of 2D slices (TIFF or PNG, one image a slice) read as one stack: chosen by what the
folder holds when no format is given, with ``--format tiff`` (TIFF slices) and ``png_stack``
too; slices in numeric order of their names (2 before 10), as the PNG stack reader orders
them; a folder mixing formats or sizes refused naming the odd file."""

import numpy as np
import pytest
from test_readers_formats import MARK, MARK_VALUE, SHAPE, as_pages, assert_names, marked_grid, only

from volviz.core.errors import VolVizError
from volviz.core.readers import format_for, read_grid


def write_tiff_slices(folder, pages, name="slice_{}.tif"):
    """Each (row, column) page as its own single-page TIFF, tifffile's writer."""
    import tifffile

    folder.mkdir(exist_ok=True)
    for n, page in enumerate(pages):
        tifffile.imwrite(folder / name.format(n), page, photometric="minisblack")
    return folder


def write_png_slices(folder, pages, name="slice_{}.png"):
    from PIL import Image

    folder.mkdir(exist_ok=True)
    for n, page in enumerate(pages):
        Image.fromarray(page).save(folder / name.format(n))
    return folder


def _expected(pages) -> np.ndarray:
    return np.stack(pages).transpose(2, 1, 0)[:, ::-1, :].astype(np.float32)


@pytest.mark.parametrize("dtype", ["uint8", "uint16", "float32"])
def test_a_folder_of_tiff_slices_is_one_stack_in_numeric_order(tmp_path, dtype):
    # 12 slices slice_0.tif .. slice_11.tif: in name order slice_10 would come before slice_2.
    grid = marked_grid(dtype, (5, 4, 12))
    folder = write_tiff_slices(tmp_path / "scan", list(as_pages(grid)))
    (folder / "notes.txt").write_text("the microscope's notes: not a slice")
    assert format_for(folder).name == "tiff"
    for options in ({}, {"format_name": "tiff"}):
        volume = only(read_grid(folder, **options))
        assert volume.shape == (5, 4, 12) and volume.field_name == "slice"
        np.testing.assert_array_equal(volume.data, grid.astype(np.float32))
        assert volume.data[MARK] == MARK_VALUE
    placed = only(read_grid(folder, voxel_size=(0.5, 0.5, 2.0)))
    np.testing.assert_allclose(placed.index_to_world_points([MARK])[0], [2.0, 0.5, 4.0])


def test_a_folder_of_png_slices_needs_no_format(tmp_path):
    pages = list(as_pages(marked_grid("uint8")))
    folder = write_png_slices(tmp_path / "ct", pages, name="img{:03d}.png")
    assert format_for(folder).name == "png_stack"
    volume = only(read_grid(folder))
    assert volume.shape == SHAPE and volume.field_name == "img"
    np.testing.assert_array_equal(volume.data, _expected(pages))
    np.testing.assert_array_equal(only(read_grid(folder, format_name="png_stack")).data, volume.data)


def test_rgb_tiff_slices_become_luminance(tmp_path):
    rng = np.random.default_rng(7)
    pages = rng.integers(0, 256, size=(3, 4, 5, 3), dtype=np.uint8)
    import tifffile

    folder = tmp_path / "rgb"
    folder.mkdir()
    for n, page in enumerate(pages):
        tifffile.imwrite(folder / f"s{n}.tiff", page, photometric="rgb")
    volume = only(read_grid(folder))
    luminance = pages.astype(np.float64) @ [0.299, 0.587, 0.114]
    np.testing.assert_array_equal(volume.data, luminance.transpose(2, 1, 0)[:, ::-1, :].astype(np.float32))


def test_a_folder_mixing_formats_or_sizes_is_refused_naming_the_odd_file(tmp_path):
    import tifffile
    from PIL import Image

    pages = list(as_pages(marked_grid("uint8", (5, 4, 4))))
    folder = write_tiff_slices(tmp_path / "mixed", pages)
    Image.fromarray(pages[0]).save(folder / "slice_4.png")
    for options in ({}, {"format_name": "tiff"}, {"format_name": "png_stack"}):
        with pytest.raises(VolVizError, match=r"slice_4\.png: .*PNG.*TIFF") as err:
            read_grid(folder, **options)
        assert_names(err, folder)
    (folder / "slice_4.png").unlink()

    tifffile.imwrite(folder / "slice_2.tif", np.zeros((4, 6), np.uint8), photometric="minisblack")
    with pytest.raises(VolVizError, match=r"slice_2\.tif: is 6x4 pixels .* but the first slice slice_0\.tif is 5x4"):
        read_grid(folder)
    tifffile.imwrite(folder / "slice_2.tif", np.zeros((3, 4, 5), np.uint8), photometric="minisblack")
    with pytest.raises(VolVizError, match=r"slice_2\.tif: holds 3 pages, not one 2D slice"):
        read_grid(folder)

    png = write_png_slices(tmp_path / "sizes", pages)
    Image.fromarray(np.zeros((4, 6), np.uint8)).save(png / "slice_3.png")
    with pytest.raises(VolVizError, match=r"slice_3\.png: is 6x4 pixels mode L, but the first slice slice_0\.png"):
        read_grid(png)


def test_a_folder_of_tiff_slices_asked_for_as_png_says_what_it_holds(tmp_path):
    folder = write_tiff_slices(tmp_path / "t", list(as_pages(marked_grid("uint8"))))
    with pytest.raises(VolVizError, match=r"holds TIFF slices, not PNG") as err:
        read_grid(folder, format_name="png_stack")
    assert_names(err, folder)
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "readme.txt").write_text("nothing to read")
    with pytest.raises(VolVizError, match="unsupported grid format"):
        read_grid(empty)
