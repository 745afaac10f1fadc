"""The grid that particles and meshes are resampled onto, as the import dialogs ask
for it: one set of properties (resolution or voxel size, the box, the backend, with
their length units) that the particle, mesh and series operators share."""

from __future__ import annotations

import bpy

from ...core import defaults

BACKEND_ITEMS = [
    ("gpu", "GPU", "Compute shader passes"),
    ("cpu", "CPU", "The NumPy reference (slow)"),
]


class GridTargetProperties:
    """Operator properties of the target grid (a mixin: the operator's own annotations
    follow these in the dialog)."""

    use_voxel_size: bpy.props.BoolProperty(
        name="Set Voxel Size", description="Use the voxel size below instead of a resolution", default=False
    )
    resolution: bpy.props.IntProperty(
        name="Resolution",
        description="Voxels along the longest side of the box",
        min=1,
        max=2048,
        default=defaults.RESOLUTION,
    )
    voxel_size: bpy.props.FloatProperty(
        name="Voxel Size", description="World size of a voxel", min=1e-12, default=0.01, unit="LENGTH"
    )
    use_bounds: bpy.props.BoolProperty(
        name="Set Bounds",
        description="Resample inside the box below (default: the data's own box; a series needs one box at "
        "every step to interpolate between steps)",
    )
    bounds_min: bpy.props.FloatVectorProperty(
        name="Min", description="Lower corner of the box", size=3, subtype="TRANSLATION", unit="LENGTH"
    )
    bounds_max: bpy.props.FloatVectorProperty(
        name="Max",
        description="Upper corner of the box",
        size=3,
        default=(1, 1, 1),
        subtype="TRANSLATION",
        unit="LENGTH",
    )
    backend: bpy.props.EnumProperty(name="Backend", description="Where to resample", items=BACKEND_ITEMS)

    def grid_options(self) -> dict:
        """The grid keywords of ``particle_steps``, ``mesh_steps`` and ``BakeOptions``."""
        return {
            "resolution": None if self.use_voxel_size else self.resolution,
            "voxel_size": self.voxel_size if self.use_voxel_size else None,
            "bounds": (tuple(self.bounds_min), tuple(self.bounds_max)) if self.use_bounds else None,
        }
