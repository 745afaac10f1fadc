"""OpenVDB files without Blender: which paths are read as one (``is_vdb``), and where a grid
goes in one (and so in Blender): voxels too small for OpenVDB and Cycles are magnified by a
power of ten, and the volume says by how much. bpy-free, so the library's ``read`` and
``volviz info`` place a file as an import does without Blender."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from .volume import Volume

# The --format name of OpenVDB files (read through Blender's openvdb, not a core reader).
VDB_FORMAT = "vdb"
VDB_EXTENSIONS = (".vdb",)


def is_vdb(path, format_name=None) -> bool:
    """Whether ``path`` is read as an OpenVDB file (its extension, or ``format_name``)."""
    return format_name == VDB_FORMAT or (format_name is None and Path(path).suffix.lower() in VDB_EXTENSIONS)


# OpenVDB refuses an affine transform whose voxels are much under this (measured on the
# bundled openvdb: 1e-4 m voxels are accepted, 1e-5 m ones "nearly singular").
VDB_MIN_VOXEL = 1e-4

# The smallest voxel a grid import places: smaller ones (a scan's millimetres, a microscope's
# micrometres) are magnified by a power of ten up to it. Cycles draws every volume about
# 0.75-0.9 mm off in object space (docs/conventions.md: measured without VolViz), 0.4 of an MRI's
# 2 mm voxel; at 1 cm or more it is under a tenth of a voxel. OpenVDB itself needs VDB_MIN_VOXEL.
MIN_PLACED_VOXEL = 1e-2


def magnified_for_vdb(volume: Volume) -> Volume:
    """``volume`` placed so that OpenVDB and Cycles hold it exactly: voxels under
    MIN_PLACED_VOXEL (a scan's millimetres, a microscope's micrometres, a cryo-EM map's
    angstroms) are magnified by the power of ten that brings them to it, and ``world_scale``
    (metres per file unit) and ``magnification`` say so (scale bars divide it out); others
    as they are."""
    smallest = min(volume.voxel_size)
    least = max(MIN_PLACED_VOXEL, VDB_MIN_VOXEL)
    if smallest >= least:
        return volume
    factor = 10.0 ** math.ceil(math.log10(least / smallest))
    magnified = np.diag([factor, factor, factor, 1.0]) @ volume.index_to_world
    return dataclasses.replace(
        volume,
        index_to_world=magnified,
        world_scale=volume.world_scale * factor,
        magnification=volume.magnification * factor,
    )
