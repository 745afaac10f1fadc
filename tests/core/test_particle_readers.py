"""Particle readers: each format through its own library, common names, --columns, bad files."""

import h5py
import meshio
import numpy as np
import pytest

from tolerances import FLOAT32_ROUNDING_REL
from volviz.core.errors import VolVizError
from volviz.core.particle_readers import read_particles
from volviz.core.particle_readers.columns import parse_columns

RNG = np.random.default_rng(2)
N = 50
POS = RNG.random((N, 3))
MASS = RNG.uniform(1, 2, N)
H = RNG.uniform(0.05, 0.1, N)
RHO = RNG.uniform(0.5, 3, N)
VEL = RNG.normal(size=(N, 3))
TEMP = RNG.uniform(100, 200, N)


def _check(p, *, has_h=True, has_rho=True):
    assert p.count == N
    np.testing.assert_allclose(p.positions, POS, rtol=FLOAT32_ROUNDING_REL)
    np.testing.assert_allclose(p.masses, MASS, rtol=FLOAT32_ROUNDING_REL)
    if has_h:
        np.testing.assert_allclose(p.smoothing_lengths, H, rtol=FLOAT32_ROUNDING_REL)
    if has_rho:
        np.testing.assert_allclose(p.densities, RHO, rtol=FLOAT32_ROUNDING_REL)


@pytest.mark.parametrize("delimiter, suffix", [(",", ".csv"), ("\t", ".tsv"), (" ", ".txt")])
def test_text_tables_with_common_column_names(tmp_path, delimiter, suffix):
    path = tmp_path / f"p{suffix}"
    table = np.column_stack([POS, MASS, H, RHO, VEL, TEMP])
    header = delimiter.join(["x", "y", "z", "m", "hsml", "rho", "vx", "vy", "vz", "temperature"])
    np.savetxt(path, table, delimiter=delimiter, header=header, comments="", fmt="%.17g")
    p = read_particles(path)
    _check(p)
    np.testing.assert_allclose(p.field_values("velocity"), np.linalg.norm(VEL, axis=1))
    np.testing.assert_allclose(p.field_values("velocity_y"), VEL[:, 1])
    assert set(p.field_names()) == {"density", "velocity", "velocity_x", "velocity_y", "velocity_z", "temperature"}


def test_columns_map_other_names(tmp_path):
    path = tmp_path / "odd.csv"
    np.savetxt(path, np.column_stack([POS, MASS, H]), delimiter=",", header="px,py,pz,weight,radius", comments="")
    p = read_particles(path, columns=parse_columns("x=px,y=py,z=pz,mass=weight,h=radius"))
    _check(p, has_rho=False)
    with pytest.raises(VolVizError, match="no particle positions"):
        read_particles(path)
    with pytest.raises(VolVizError, match="column 'nope' for mass not found"):
        read_particles(path, columns={"x": "px", "y": "py", "z": "pz", "mass": "nope"})


def test_npz_with_a_position_array(tmp_path):
    path = tmp_path / "p.npz"
    np.savez(path, pos=POS, mass=MASS, h=H, density=RHO, velocity=VEL)
    p = read_particles(path)
    _check(p)
    np.testing.assert_allclose(p.fields["velocity"], VEL)


def test_swift_snapshot_layout_with_units(tmp_path):
    path = tmp_path / "snap_0007.hdf5"
    with h5py.File(path, "w") as f:
        g = f.create_group("PartType0")
        g["Coordinates"] = POS
        g["Masses"] = MASS
        g["SmoothingLengths"] = H
        g["Densities"] = RHO
        g["InternalEnergies"] = TEMP
        g["InternalEnergies"].attrs["Expression for physical CGS units"] = b"1.0e10 cm^2 s^-2"
        g["Velocities"] = VEL
        f.create_group("PartType1")["Coordinates"] = RNG.random((7, 3))
    p = read_particles(path)
    _check(p)
    assert p.units["InternalEnergies"] == "1.0e10 cm^2 s^-2"
    assert read_particles(path, part_type=1).count == 7


def test_gadget_masses_from_the_mass_table(tmp_path):
    path = tmp_path / "snapshot_000.hdf5"
    with h5py.File(path, "w") as f:
        f.create_group("Header").attrs["MassTable"] = np.array([0.25, 0, 0, 0, 0, 0])
        g = f.create_group("PartType0")
        g["Coordinates"] = POS
        g["SmoothingLength"] = H
        g["Density"] = RHO
    notes = []
    p = read_particles(path, notes=notes)
    np.testing.assert_allclose(p.masses, 0.25)
    assert any("MassTable" in n for n in notes)


def test_generic_hdf5_with_a_group_and_dataset_names(tmp_path):
    path = tmp_path / "sim.h5"
    with h5py.File(path, "w") as f:
        g = f.create_group("fluid")
        g["r"] = POS
        g["mass"] = MASS
        g["smoothing"] = H
    p = read_particles(path, group="fluid", columns={"position": "r", "h": "smoothing"})
    _check(p, has_rho=False)


@pytest.mark.parametrize("suffix", [".vtu", ".vtk", ".ply"])
def test_point_meshes_through_meshio(tmp_path, suffix):
    path = tmp_path / f"fluid{suffix}"
    cells = [("vertex", np.arange(N).reshape(-1, 1))]
    point_data = {"Mass": MASS, "h": H, "Rhop": RHO}
    if suffix != ".ply":
        point_data["Vel"] = VEL
    meshio.write(path, meshio.Mesh(POS, cells, point_data=point_data), binary=False if suffix == ".ply" else True)
    p = read_particles(path)
    _check(p)


def test_vtp_points_through_vtk(tmp_path):
    vtk = pytest.importorskip("vtkmodules.vtkCommonDataModel")
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter

    poly = vtk.vtkPolyData()
    points = vtkPoints()
    points.SetData(numpy_to_vtk(POS))
    poly.SetPoints(points)
    for name, values in (("Mass", MASS), ("h", H), ("Rhop", RHO), ("Vel", VEL)):
        array = numpy_to_vtk(np.ascontiguousarray(values))
        array.SetName(name)
        poly.GetPointData().AddArray(array)
    writer = vtkXMLPolyDataWriter()
    writer.SetFileName(str(tmp_path / "PartFluid_0001.vtp"))
    writer.SetInputData(poly)
    writer.Write()
    p = read_particles(tmp_path / "PartFluid_0001.vtp")
    _check(p)
    np.testing.assert_allclose(p.fields["Vel"], VEL)


@pytest.mark.parametrize(
    "content, match",
    [
        ("", "empty file"),
        ("x,y,z\n1,2,3\n4,five,6\n", "not a numeric table"),
        ("x,y,z\n1,2,3\n4,5\n", "not a numeric table"),
        ("x,x,z\n1,2,3\n", "repeated column names"),
        ("x,y,z,m\n1,2,3,nan\n", "mass of particle 0"),
        ("x,y,z\n", "holds no particles"),
    ],
)
def test_bad_tables_are_clear_errors(tmp_path, content, match):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    with pytest.raises(VolVizError, match=match) as err:
        read_particles(path)
    assert str(path) in str(err.value)


def test_missing_file_and_unknown_format(tmp_path):
    with pytest.raises(VolVizError, match="file not found"):
        read_particles(tmp_path / "none.csv")
    (tmp_path / "p.xyz").write_text("1 2 3")
    with pytest.raises(VolVizError, match="unsupported particle format"):
        read_particles(tmp_path / "p.xyz")
    (tmp_path / "broken.hdf5").write_bytes(b"not hdf5")
    with pytest.raises(VolVizError, match="not a readable HDF5"):
        read_particles(tmp_path / "broken.hdf5")


def test_dualsphysics_style_names_with_units_and_semicolons(tmp_path):
    """'Pos.x [m];...;Vel.x [m/s];...;Rhop [kg/m^3];Mass [kg]': positions, velocity, density, mass."""
    path = tmp_path / "PartFluid_0000.csv"
    header = "Pos.x [m];Pos.y [m];Pos.z [m];Idp;Vel.x [m/s];Vel.y [m/s];Vel.z [m/s];Rhop [kg/m^3];Mass [kg]"
    table = np.column_stack([POS, np.arange(N), VEL, RHO, MASS])
    np.savetxt(path, table, delimiter=";", header=header, comments="", fmt="%.17g")
    p = read_particles(path)
    _check(p, has_h=False)
    np.testing.assert_allclose(p.fields["velocity"], VEL)
    assert "Idp" in p.fields
