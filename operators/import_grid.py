"""Import a grid file: read it, write it as OpenVDB, make a Volume object."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..addon.errors import VolVizError
from ..addon.grid_readers import read_grid
from ..addon.transfer_function import TransferFunction, default_extinction, default_for
from ..addon.volume import Volume
from .vdb_files import write_vdb
from .volume_object import create_volume_object


@dataclass(frozen=True)
class ImportResult:
    volume: Volume
    tf: TransferFunction
    vdb_path: Path
    object_name: str | None


def default_transfer_function(volume: Volume, preset: str = "grey_ramp") -> TransferFunction:
    extent = float(np.ptp(volume.world_corners(), axis=0).max())
    return default_for(volume.data, default_extinction(extent), preset)


def import_grid(
    path,
    vdb_path=None,
    *,
    voxel_size=1.0,
    origin=(0.0, 0.0, 0.0),
    field_name=None,
    preset: str = "grey_ramp",
    style: str = "scattering",
    collection=None,
) -> ImportResult:
    """Read ``path``, write ``vdb_path`` (default: beside the input) and, when a
    collection is given, link a Volume object for it there.

    Everything that can fail on bad input (reading, validation, writing) runs
    before any Blender datablock is made.
    """
    path = Path(path)
    volume = read_grid(path, voxel_size=voxel_size, origin=origin, field_name=field_name)
    tf = default_transfer_function(volume, preset)
    vdb_path = Path(vdb_path) if vdb_path else path.with_suffix(".vdb")
    if vdb_path.resolve() == path.resolve():
        raise VolVizError("output would overwrite the input", path=path)
    write_vdb(vdb_path, [volume])
    name = None
    if collection is not None:
        obj = create_volume_object(
            collection,
            vdb_path,
            volume.field_name,
            tf,
            name=f"{path.stem} {volume.field_name}" if field_name else path.stem,
            preset=preset,
            style=style,
        )
        name = obj.name
    return ImportResult(volume, tf, vdb_path, name)


import bpy  # noqa: E402  (operator classes below; the function above is the API)
from bpy_extras.io_utils import ImportHelper  # noqa: E402


class VOLVIZ_OT_import_grid(bpy.types.Operator, ImportHelper):
    """Import a 3D grid (.npy) as an OpenVDB-backed Volume with a transfer-function material"""

    bl_idname = "volviz.import_grid"
    bl_label = "Import Grid (VolViz)"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".npy"
    filter_glob: bpy.props.StringProperty(default="*.npy", options={"HIDDEN"})
    voxel_size: bpy.props.FloatVectorProperty(
        name="Voxel Size",
        description="World size of one voxel along x, y, z",
        size=3,
        default=(0.01, 0.01, 0.01),
        min=1e-12,
        subtype="XYZ_LENGTH",
        unit="LENGTH",
    )
    origin: bpy.props.FloatVectorProperty(
        name="Origin",
        description="World position of voxel (0, 0, 0)",
        size=3,
        default=(0.0, 0.0, 0.0),
        subtype="TRANSLATION",
        unit="LENGTH",
    )
    field_name: bpy.props.StringProperty(
        name="Field", description="Name of the grid (empty: the file name)", default=""
    )
    preset: bpy.props.EnumProperty(
        name="Transfer Function",
        description="Initial transfer function",
        items=[
            ("grey_ramp", "Grey Ramp", "White, extinction rising with the value"),
            ("cool_to_warm", "Cool to Warm", "Diverging blue-red map for CFD fields"),
        ],
    )

    def execute(self, context):
        try:
            result = import_grid(
                self.filepath,
                voxel_size=tuple(self.voxel_size),
                origin=tuple(self.origin),
                field_name=self.field_name or None,
                preset=self.preset,
                collection=context.collection,
            )
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        obj = bpy.data.objects[result.object_name]
        for other in context.selected_objects:
            other.select_set(False)
        obj.select_set(True)
        context.view_layer.objects.active = obj
        self.report({"INFO"}, f"Imported {result.volume.shape} grid to {result.vdb_path}")
        return {"FINISHED"}


def menu_import(self, context):
    self.layout.operator(VOLVIZ_OT_import_grid.bl_idname, text="Volume Grid (VolViz, .npy)")


classes = (VOLVIZ_OT_import_grid,)
