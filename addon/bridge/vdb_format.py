"""What VolViz's OpenVDB reading and writing share: Blender's bundled ``openvdb`` module,
the smallest voxel OpenVDB holds, and the grid metadata keys VolViz writes and reads back."""

from __future__ import annotations

from ...core.vdb_placement import VDB_MIN_VOXEL  # noqa: F401  (OpenVDB's smallest voxel, here as before)


def openvdb_module():
    """Blender's own openvdb (importable only after expose_bundled_modules)."""
    import bpy

    bpy.utils.expose_bundled_modules()
    import openvdb

    return openvdb


# The grid metadata that keeps a magnified volume's Volume.magnification in its VDB.
MAGNIFICATION_METADATA = "volviz_magnification"


# The grid metadata giving the index box of the data VolViz wrote (its first and last voxel);
# around it the grid holds one ring of copies of the data's faces (``_ringed_grid``).
DATA_MIN_METADATA, DATA_MAX_METADATA = "volviz_data_min", "volviz_data_max"


# The grid metadata of a microscopy channel: its index in its file and its display colour.
CHANNEL_METADATA, CHANNEL_COLOR_METADATA = "volviz_channel", "volviz_channel_color"


# The grid metadata of a volume whose world coordinates are not metres (``Volume.world_unit``:
# particles kept in their file's Mpc): the unit, and the metres in one (``world_scale``).
LENGTH_UNIT_METADATA, METRES_PER_UNIT_METADATA = "volviz_length_unit", "volviz_metres_per_unit"
