"""What kind of data a file holds, by its extension: the import menus' filters,
the series bake and the command line read the lists from here.

An extension that several kinds read goes to the first of grid, mesh, particles
(``.npz`` and legacy ``.vtk`` are grids, ``.vtu`` a mesh); ``--kind`` or the
dialog's Kind names another."""

from __future__ import annotations

from pathlib import Path

from .exodus import EXODUS_SUFFIXES
from .fe_files import XDMF_SUFFIXES
from .particle_readers import PARTICLE_FORMATS
from .readers import FORMATS
from .vdb_placement import VDB_EXTENSIONS

KINDS = ("grid", "particles", "mesh")
GRID_EXTENSIONS = FORMATS.extensions() + VDB_EXTENSIONS
# meshio's volume-mesh formats that VolViz scan-converts, and Exodus II.
MESH_EXTENSIONS = (".vtu", ".vtk", ".msh", ".inp", *EXODUS_SUFFIXES, *XDMF_SUFFIXES, ".bdf", ".nas", ".fem")
PARTICLE_EXTENSIONS = PARTICLE_FORMATS.extensions()


def kind_of(path) -> str:
    """grid, mesh or particles, by the file's extension (grid when none claims it)."""
    name = Path(path).name.lower()
    for kind, extensions in (("grid", GRID_EXTENSIONS), ("mesh", MESH_EXTENSIONS), ("particles", PARTICLE_EXTENSIONS)):
        if name.endswith(extensions):
            return kind
    return "grid"
