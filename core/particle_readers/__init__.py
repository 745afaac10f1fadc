"""Particle readers: files to Particles, chosen by format name or extension.

Every reader is ``read_x(path, *, columns, notes, **options) -> Particles``:
``columns`` maps roles (x, y, z, position, mass, h, density) to the file's
names where they are not the common ones; ``notes`` collects what the reader
assumed. Bad files raise VolVizError naming the file, the element and the reason.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ReadError, VolVizError, errors_of_kind, reading
from ..format_registry import FileFormat, FormatRegistry
from ..readers.input_checks import check_regular_file
from .hdf5_snapshots import read_hdf5
from .numpy_archives import read_npz
from .point_meshes import read_meshio_points, read_vtp
from .text_tables import read_table

PARTICLE_FORMATS = FormatRegistry("particle")
ParticleFormat = FileFormat


def register_particle_format(fmt: ParticleFormat) -> None:
    PARTICLE_FORMATS.register(fmt)


register_particle_format(ParticleFormat("csv", "CSV / TSV table", (".csv", ".tsv", ".txt", ".dat"), read_table))
register_particle_format(ParticleFormat("npz", "NumPy archive", (".npz",), read_npz))
register_particle_format(ParticleFormat("hdf5", "HDF5 (SWIFT, Gadget, generic)", (".hdf5", ".h5", ".hdf"), read_hdf5))
register_particle_format(ParticleFormat("vtk", "VTK points (.vtu, .vtk)", (".vtu", ".vtk"), read_meshio_points))
register_particle_format(ParticleFormat("vtp", "VTK PolyData points", (".vtp",), read_vtp))
register_particle_format(ParticleFormat("ply", "PLY points", (".ply",), read_meshio_points))


def particle_format_for(path, format_name: str | None = None) -> ParticleFormat:
    """The format named, or the one whose extension the file has (``FormatRegistry.for_path``)."""
    return PARTICLE_FORMATS.for_path(path, format_name)


@errors_of_kind(ReadError)
def read_particles(path, *, format_name: str | None = None, columns=None, notes=None, **options):
    """Read a particle file (see the module docstring)."""
    path = Path(path)
    check_regular_file(path)
    if not path.is_file():
        raise VolVizError("file not found" if not path.exists() else "is a folder, not a particle file", path=path)
    fmt = particle_format_for(path, format_name)
    with reading(path, f"{fmt.label} file"):
        return fmt.read(path, columns=columns, notes=notes, **options)
