"""File > Import > SPH Particles, and resampling one more particle field: the operators
(the work is ``addon.bridge.import_particles``)."""

from __future__ import annotations

from pathlib import Path

import bpy

from ..addon.bridge.fields_on_demand import AddFieldOperator, field_menu
from ..addon.bridge.grid_target import GridTargetProperties
from ..addon.bridge.import_particles import SOURCE_KEY, finish_particle_import, resample_field
from ..addon.bridge.particles_out_of_core import link_out_of_core, out_of_core_import_steps
from ..addon.bridge.resample_passes import sph_pass
from ..addon.ui.import_dialog import ImportDialog
from ..addon.ui.stepped_operator import SteppedOperator
from ..core.file_kinds import PARTICLE_EXTENSIONS
from ..core.particle_pipeline import ParticleSource, particle_steps
from ..core.particle_readers.columns import parse_columns
from ..core.particles import DENSITY_FIELD
from ..core.sph_deposit import QUALITY_PRESETS, quality_settings
from ..core.sph_estimates import DEFAULT_NEIGHBOURS, SMOOTHING_METHODS
from ..core.sph_kernels import KERNELS

KERNEL_ITEMS = [(k, k.replace("_", " ").title(), f"The {k} kernel (support 2h)") for k in KERNELS]


class VOLVIZ_OT_import_particles(SteppedOperator, GridTargetProperties, ImportDialog, bpy.types.Operator):
    """Import SPH particles and resample them to a volume on the GPU (Esc cancels)"""

    bl_idname = "volviz.import_particles"
    bl_label = "Import SPH Particles (VolViz)"
    cancel_message = "Particle import cancelled; nothing made"
    bl_options = {"REGISTER", "UNDO"}
    filename_ext = ".csv"
    filter_glob: bpy.props.StringProperty(default=";".join(f"*{e}" for e in PARTICLE_EXTENSIONS), options={"HIDDEN"})
    fields: bpy.props.StringProperty(
        name="Fields",
        description="Comma-separated fields to resample (density is the SPH mass density; "
        "others need per-particle densities, estimated when missing)",
        default=DENSITY_FIELD,
    )
    vectors: bpy.props.StringProperty(
        name="Vector Fields",
        description="Comma-separated particle vectors kept as vectors (the mass-weighted mean per voxel, a vector "
        "grid for streamlines and glyphs; its magnitude a field), e.g. velocity",
        default="",
    )
    columns: bpy.props.StringProperty(
        name="Columns", description="Map roles to the file's names: x=COL,y=COL,z=COL,mass=COL,h=COL,density=COL"
    )
    kernel: bpy.props.EnumProperty(name="Kernel", description="SPH smoothing kernel", items=KERNEL_ITEMS)
    quality: bpy.props.EnumProperty(
        name="Quality",
        description="How particles are deposited: coarse levels for large ones, cell integrals below a voxel",
        items=[(key, label, text) for key, (label, text, _) in QUALITY_PRESETS.items()],
        default="default",
    )
    normalize: bpy.props.BoolProperty(
        name="Normalise Fields", description="Shepard-normalise the fields other than density (intensive quantities)"
    )
    part_type: bpy.props.IntProperty(
        name="Particle Type",
        description="HDF5 snapshots (SWIFT, Gadget, AREPO): the PartType group read (0 gas, 1 dark matter, 4 stars, "
        "5 black holes)",
        min=0,
        max=9,
        default=0,
    )
    smoothing: bpy.props.EnumProperty(
        name="Smoothing Lengths",
        description="How missing smoothing lengths h are estimated",
        items=[
            ("knn", "Neighbours", "h = half the distance to the k-th nearest neighbour"),
            ("eta", "Density", "h = eta (m / rho)^(1/3) from each particle's mass and density"),
        ],
        default=SMOOTHING_METHODS[0],
    )
    neighbours: bpy.props.IntProperty(
        name="Neighbours",
        description="k, for smoothing lengths from neighbours",
        min=2,
        max=512,
        default=DEFAULT_NEIGHBOURS,
    )
    log_scale: bpy.props.BoolProperty(
        name="Log Scale",
        description="Map log10 of the field (densities spanning decades), over its positive values",
        default=False,
    )
    point_cloud: bpy.props.BoolProperty(
        name="Particles as Points", description="Also make a point object of the particles, for context"
    )
    memory_budget: bpy.props.FloatProperty(
        name="Memory Budget (GiB)",
        description="0: in memory. Else an HDF5 snapshot larger than memory is read out of core within this budget: "
        "in slices, binned to tiles, deposited a tile at a time into a sparse VDB (smoothing lengths from the file)",
        min=0.0,
        default=0.0,
    )

    def _start(self):
        self._source = ParticleSource(
            self.filepath, None, parse_columns(self.columns), self.part_type, self.smoothing, self.neighbours
        )
        self._settings = quality_settings(self.quality, kernel=self.kernel, normalize=self.normalize)
        fields = tuple(f.strip() for f in self.fields.split(",") if f.strip()) or (DENSITY_FIELD,)
        vectors = tuple(v.strip() for v in self.vectors.split(",") if v.strip())
        if self.memory_budget > 0:
            self._steps = out_of_core_import_steps(
                self._source, int(self.memory_budget * 2**30), self.vdb_output(), backend=self.backend, fields=fields,
                vectors=vectors, settings=self._settings, **self.grid_options(),
            )  # fmt: skip
            return
        self._steps = particle_steps(
            self._source,
            sph_pass(self.backend),
            fields=fields,
            vectors=vectors,
            settings=self._settings,
            **self.grid_options(),
        )

    def _finish(self, context, result):
        if self.memory_budget > 0:
            self._finish_out_of_core(context, *result)
            return
        result = finish_particle_import(
            result,
            path=self.filepath,
            vdb_path=self.vdb_output(),
            source=self._source,
            settings=self._settings,
            collection=context.collection,
            point_cloud=self.point_cloud,
            log_scale=self.log_scale,
        )
        self._show(context, bpy.data.objects[result.object_names[0]])
        r = result.report.as_dict()
        self.report(
            {"INFO"},
            f"Resampled {r['particles']} particles to {result.grid.shape} "
            f"(mass on grid / total - 1 = {r['mass_error']:.2g}; {r['particles_outside']} outside)",
        )

    def _show(self, context, obj) -> None:
        """The new volume selected and active alone, the scene made render-ready."""
        for other in context.selected_objects:
            other.select_set(False)
        obj.select_set(True)
        context.view_layer.objects.active = obj
        self.make_render_ready(context)

    def _finish_out_of_core(self, context, result, vdb_path):
        name = Path(self.filepath).name.split(".")[0]
        self._show(context, link_out_of_core(result, vdb_path, context.collection, name, self.filepath, self.log_scale))
        r = result.report.as_dict()
        self.report(
            {"INFO"},
            f"Resampled {r['particles']} particles out of core to {result.grid.shape} in tiles of "
            f"{result.tiling.tile}^3 (mass on grid / total - 1 = {r['mass_error']:.2g})",
        )


_field_items = field_menu(SOURCE_KEY, "resample")


class VOLVIZ_OT_resample_particle_field(AddFieldOperator, bpy.types.Operator):
    """Resample one more particle field onto this volume's grid and show it (fields already resampled are kept)"""

    bl_idname = "volviz.resample_particle_field"
    bl_label = "Resample Particle Field"
    source_key = SOURCE_KEY
    add_field = staticmethod(resample_field)
    field_name: bpy.props.EnumProperty(
        name="Field", description="The particle field to show (resampled first when it is not yet)", items=_field_items
    )


classes = (VOLVIZ_OT_import_particles, VOLVIZ_OT_resample_particle_field)


def menu_import(self, context):
    self.layout.operator(VOLVIZ_OT_import_particles.bl_idname, text="SPH Particles")
