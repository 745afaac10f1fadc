"""The length unit of an SPH snapshot: SWIFT's ``Units`` group (``Unit length in cgs (U_L)``),
Gadget-4's ``UnitLength_in_cm`` (in ``Parameters`` or ``Header``) recognised as Mpc, kpc, pc,
AU, km, m or cm (within 1e-3 relative, else "N cm"). The particles keep the file's numbers as
positions (Blender units) and carry the unit through the resampled Volume (``length_unit``,
``world_scale`` the metres in one, ``world_unit``) into the VDB's grid metadata and the scale
bar, which says "10 Mpc", not "10 m".

And a ``--part-type`` the file does not hold names the types it does (``PartType0 (gas, 1000
particles)``), on the command line and in the Import SPH Particles dialog.
"""

import json

import h5py
import numpy as np
import pytest

from tolerances import FLOAT64_ROUNDING_REL, SWIFT_NAMED_UNIT_REL
from volviz.core.errors import VolVizError
from volviz.core.particle_readers import read_particles

MPC_CM = 3.08567758e24


def write_snapshot(path, n=1000, *, units=None, gadget_units=None, part_type=0, box=10.0, seed=4):
    """A SWIFT-like snapshot: ``PartType<part_type>`` (a blob in a ``box`` wide box: Coordinates,
    Masses, SmoothingLengths), a Header counting it, and SWIFT's ``Units`` group with U_L in cm
    (``units``) or Gadget-4's ``UnitLength_in_cm`` in ``Parameters`` (``gadget_units``)."""
    rng = np.random.default_rng(seed)
    positions = np.clip(rng.normal(box / 2, box / 8, size=(n, 3)), 0.0, box)
    with h5py.File(path, "w") as f:
        header = f.create_group("Header")
        counts = np.zeros(6, np.int64)
        counts[part_type] = n
        header.attrs["NumPart_ThisFile"] = counts
        header.attrs["BoxSize"] = np.full(3, box)
        group = f.create_group(f"PartType{part_type}")
        group.create_dataset("Coordinates", data=positions)
        group.create_dataset("Masses", data=np.full(n, 1.0 / n))
        group.create_dataset("SmoothingLengths", data=np.full(n, box / 20))
        if units is not None:
            cgs = f.create_group("Units")
            cgs.attrs["Unit length in cgs (U_L)"] = np.array([units])
            cgs.attrs["Unit mass in cgs (U_M)"] = np.array([1.98841e43])
            cgs.attrs["Unit time in cgs (U_t)"] = np.array([3.08567758e19])
        if gadget_units is not None:
            f.create_group("Parameters").attrs["UnitLength_in_cm"] = gadget_units
    return path


# -- the reader ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "u_l, name, metres",
    [
        (MPC_CM, "Mpc", 3.08567758e22),
        (MPC_CM * (1 + 5e-4), "Mpc", 3.08567758e22),
        (3.085678e21, "kpc", 3.08567758e19),
        (3.08567758e18, "pc", 3.08567758e16),
        (1.495978707e13, "AU", 1.495978707e11),
        (1e5, "km", 1e3),
        (100.0, "m", 1.0),
        (1.0, "cm", 1e-2),
        (2.5e10, "2.5e+10 cm", 2.5e8),
    ],
)
def test_a_swift_snapshots_length_unit_is_recognised(tmp_path, u_l, name, metres):
    notes = []
    particles = read_particles(write_snapshot(tmp_path / "snap.hdf5", units=u_l), notes=notes)
    assert particles.length_unit == name
    assert particles.metres_per_unit == pytest.approx(
        metres, rel=SWIFT_NAMED_UNIT_REL if name != "2.5e+10 cm" else FLOAT64_ROUNDING_REL
    )
    assert particles.positions.max() <= 10.0  # the file's numbers, not metres
    assert any(name in note and "U_L" in note for note in notes), notes


def test_gadget4_states_its_length_unit_in_its_parameters_or_header(tmp_path):
    particles = read_particles(write_snapshot(tmp_path / "g.hdf5", gadget_units=3.085678e21))
    assert (particles.length_unit, particles.metres_per_unit) == ("kpc", pytest.approx(3.085678e19))
    path = write_snapshot(tmp_path / "h.hdf5")
    with h5py.File(path, "a") as f:
        f["Header"].attrs["UnitLength_in_cm"] = MPC_CM
    assert read_particles(path).length_unit == "Mpc"
    plain = read_particles(write_snapshot(tmp_path / "plain.hdf5"))
    assert (plain.length_unit, plain.metres_per_unit) == ("", 1.0)


def test_the_resampled_volumes_carry_the_length_unit(tmp_path):
    from volviz.core.particle_pipeline import ParticleSource, cpu_resample, particle_steps
    from volviz.core.progress import run_steps

    path = write_snapshot(tmp_path / "snap.hdf5", units=MPC_CM)
    result = run_steps(particle_steps(ParticleSource(str(path)), cpu_resample, resolution=16))
    (volume,) = result.volumes
    assert (volume.length_unit, volume.world_unit) == ("Mpc", "Mpc")
    assert volume.world_scale == pytest.approx(3.08567758e22)
    assert np.ptp(volume.world_corners(), axis=0).max() < 20.0  # placed in the file's Mpc numbers
    stats = volume.stats().as_dict()
    assert (stats["file_length_unit"], stats["world_unit"]) == ("Mpc", "Mpc")


@pytest.mark.parametrize("part_type", [1, 4])
def test_a_part_type_the_file_lacks_names_the_types_it_holds(tmp_path, part_type):
    path = write_snapshot(tmp_path / "gas.hdf5")
    with pytest.raises(VolVizError) as err:
        read_particles(path, part_type=part_type)
    message = str(err.value)
    assert str(path) in message
    assert f"no PartType{part_type}" in message
    assert "the file holds PartType0 (gas, 1000 particles); give --part-type 0" in message
    with h5py.File(path, "a") as f:
        f.create_group("PartType4").create_dataset("Coordinates", data=np.zeros((20, 3)))
    with pytest.raises(VolVizError, match=r"PartType0 \(gas, 1000 particles\), PartType4 \(stars, 20 particles\)"):
        read_particles(path, part_type=1)


# -- journeys ------------------------------------------------------------------------------------


def test_resample_sph_writes_the_unit_and_the_scale_bar_says_mpc(addon, scene, tmp_path, capsys):
    import bpy

    from volviz.core import legend

    path = write_snapshot(tmp_path / "snap.hdf5", units=MPC_CM)
    vdb = tmp_path / "snap.vdb"
    main = addon.cli.command_line.main
    assert main(["resample-sph", str(path), "--out", str(vdb), "--backend", "cpu", "--resolution", "24", "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    grid = out["grids"][0]
    assert (grid["file_length_unit"], grid["world_unit"]) == ("Mpc", "Mpc")
    # The VDB's grid metadata states it, and a VDB read back has it.
    vdb_read = addon.addon.bridge.vdb_read
    vdb_format = addon.addon.bridge.vdb_format
    (header,) = vdb_format.openvdb_module().readAllGridMetadata(str(vdb))
    assert header[vdb_format.LENGTH_UNIT_METADATA] == "Mpc"
    (volume,) = vdb_read.read_vdb(vdb)
    assert (volume.length_unit, volume.world_unit) == ("Mpc", "Mpc")
    assert volume.world_scale == pytest.approx(3.08567758e22)

    # The scale bar of a render of it, in Mpc: the layout's label and its image.
    (name,) = addon.addon.bridge.import_grid.import_grid(vdb, collection=scene.collection).object_names
    corners = addon.addon.bridge.scene_setup.volume_corners(scene)
    cam = addon.core.camera.frame_points(corners, 200, 160, direction=(0.0, 0.0, 1.0), up=(0.0, 1.0, 0.0))
    addon.addon.bridge.scene_setup.add_camera(scene, cam)
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 200, 160, 100
    camera = addon.addon.bridge.scene_snapshot.camera_from_blender(scene)
    layout = addon.addon.bridge.legends.legends_for(scene, camera, None, color_bar=False, scale=True)
    ((bar, _),) = layout
    ((length, label, _),) = bar.ticks
    assert label == f"{legend.tick_label(length, [length])} Mpc" and 1.0 <= length <= 10.0, label
    centre = addon.addon.bridge.volume_object.box_corners(bpy.data.objects[name]).mean(axis=0)
    expected = legend.scale_bar(legend.file_units_per_pixel(camera, centre), "Mpc", legend.SCALE_BAR_PX, bar.font_size)
    np.testing.assert_array_equal(bar.rgba, expected.rgba)


def test_the_import_dialog_names_the_particle_types_the_file_holds(addon, scene, tmp_path):
    import bpy

    path = write_snapshot(tmp_path / "gas.hdf5")
    with pytest.raises(RuntimeError) as err:
        bpy.ops.volviz.import_particles(filepath=str(path), part_type=1)
    assert "the file holds PartType0 (gas, 1000 particles)" in str(err.value)
    assert not [o for o in scene.objects if o.type == "VOLUME"]
