"""Plot Over Line between two Empties, as a user runs it on a volume they moved: the CSV's
values equal the multilinear field the volume holds (trilinear sampling is exact for it) at
the points, the PNG is written, a missing Empty is named and writes nothing."""

import numpy as np
import pytest

from tolerances import PROBE_EXACT


def _field(i, j, k):
    return 1.0 + 0.2 * i - 0.1 * j + 0.05 * k + 0.01 * i * j - 0.02 * j * k + 0.003 * i * j * k


def test_the_profile_between_two_empties_is_the_field_there(addon, scene, tmp_path):
    import bpy

    i, j, k = np.meshgrid(np.arange(10), np.arange(8), np.arange(6), indexing="ij")
    np.save(tmp_path / "f.npy", _field(i, j, k).astype(np.float64))
    assert bpy.ops.volviz.import_grid(filepath=str(tmp_path / "f.npy"), use_voxel_size=True, voxel_size=(0.5,) * 3)
    volume = bpy.context.active_object
    volume.location = (1.0, -2.0, 0.5)  # the user moves and scales it
    volume.scale = (2.0, 2.0, 2.0)
    bpy.context.view_layer.update()
    a, b = np.array([1.5, -1.0, 1.0]), np.array([9.0, 4.0, 4.5])
    for name, where in (("A", a), ("B", b)):
        bpy.ops.object.empty_add(location=tuple(where))
        bpy.context.active_object.name = name
    bpy.context.view_layer.objects.active = volume
    out = tmp_path / "profile.png"
    done = bpy.ops.volviz.plot_over_line(start_object="A", end_object="B", samples=50, filepath=str(out))
    assert done == {"FINISHED"} and out.stat().st_size > 5000
    table = np.genfromtxt(out.with_suffix(".csv"), delimiter=",", skip_header=1)
    points, values = table[:, 1:4], table[:, 4]
    np.testing.assert_allclose(points[[0, -1]], [a, b], rtol=1e-8)  # the CSV keeps 9 digits
    assert abs(table[-1, 0] / np.linalg.norm(b - a) - 1) < 1e-8
    # World point -> voxel index: (p - location) / scale / voxel size.
    ijk = (points - [1.0, -2.0, 0.5]) / 2.0 / 0.5
    inside = np.all((ijk >= 0) & (ijk <= [9, 7, 5]), axis=1)
    assert inside.sum() > 10 and np.all(np.isnan(values[~inside]))
    np.testing.assert_allclose(values[inside], _field(*ijk[inside].T), atol=PROBE_EXACT, rtol=PROBE_EXACT)


def test_a_missing_empty_is_named_and_nothing_written(addon, volume_obj, tmp_path):
    import bpy

    out = tmp_path / "none.png"
    with pytest.raises(RuntimeError, match="no object named 'Nope'"):
        bpy.ops.volviz.plot_over_line(start_object="Nope", end_object="Nope", filepath=str(out))
    assert not out.exists() and not out.with_suffix(".csv").exists()
