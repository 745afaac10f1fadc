"""Particle readers: files to Particles, chosen by format name or extension.

Every reader is ``read_x(path, *, columns, notes, **options) -> Particles``:
``columns`` maps roles (x, y, z, position, mass, h, density) to the file's
names where they are not the common ones; ``notes`` collects what the reader
assumed. Bad files raise VolVizError naming the file, the element and the reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import VolVizError
from .hdf5_snapshots import read_hdf5
from .numpy_archives import read_npz
from .point_meshes import read_meshio_points, read_vtp
from .text_tables import read_table


@dataclass(frozen=True)
class ParticleFormat:
    name: str
    label: str
    extensions: tuple[str, ...]
    read: object


PARTICLE_FORMATS: dict[str, ParticleFormat] = {}


def register_particle_format(fmt: ParticleFormat) -> None:
    PARTICLE_FORMATS[fmt.name] = fmt


register_particle_format(ParticleFormat("csv", "CSV / TSV table", (".csv", ".tsv", ".txt", ".dat"), read_table))
register_particle_format(ParticleFormat("npz", "NumPy archive", (".npz",), read_npz))
register_particle_format(ParticleFormat("hdf5", "HDF5 (SWIFT, Gadget, generic)", (".hdf5", ".h5", ".hdf"), read_hdf5))
register_particle_format(ParticleFormat("vtk", "VTK points (.vtu, .vtk)", (".vtu", ".vtk"), read_meshio_points))
register_particle_format(ParticleFormat("vtp", "VTK PolyData points", (".vtp",), read_vtp))
register_particle_format(ParticleFormat("ply", "PLY points", (".ply",), read_meshio_points))


def particle_format_for(path, format_name: str | None = None) -> ParticleFormat:
    if format_name:
        if format_name not in PARTICLE_FORMATS:
            raise VolVizError(
                f"unknown particle format {format_name!r} (known: {', '.join(PARTICLE_FORMATS)})", path=path
            )
        return PARTICLE_FORMATS[format_name]
    name = Path(path).name.lower()
    for fmt in PARTICLE_FORMATS.values():
        if name.endswith(fmt.extensions):
            return fmt
    known = ", ".join(ext for fmt in PARTICLE_FORMATS.values() for ext in fmt.extensions)
    raise VolVizError(f"unsupported particle format (known extensions: {known}; or name one with --format)", path=path)


def read_particles(path, *, format_name: str | None = None, columns=None, notes=None, **options):
    """Read a particle file (see the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    fmt = particle_format_for(path, format_name)
    return fmt.read(path, columns=columns, notes=notes, **options)
