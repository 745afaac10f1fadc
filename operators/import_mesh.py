"""Import a finite-element mesh: read it (meshio), scan-convert the fields in use
onto a grid (GPU pass or CPU reference), write OpenVDB, make one Volume object
with a grid per field and, optionally, the mesh's outer surface for context.

``mesh_steps`` is the job as a generator of (stage, done, total) (the modal
operator shows progress and cancels between stages); ``import_fe_mesh`` is the
Python API behind the operator and ``volviz resample-fe``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import bpy
import numpy as np
from bpy_extras.io_utils import ImportHelper

from ..core.errors import VolVizError
from ..core.exodus import EXODUS_SUFFIXES
from ..core.fe_mesh import read_fe_mesh
from ..core.fe_surface import outer_faces
from ..core.progress import run_steps
from ..core.scan_convert import plan_scan, scan_convert_cpu
from ..core.sph_grid import make_grid
from ..core.volume import Volume
from ..addon.fields_on_demand import add_field, field_menu
from .import_grid import object_with_default_tf
from ..addon.stepped_operator import SteppedOperator
from ..addon.vdb_files import vdb_output_path, write_vdb
from ..addon.volume_object import remove_objects

BACKENDS = ("gpu", "cpu")
SOURCE_KEY = "volviz_mesh"  # object custom property: JSON of the mesh source, grid and fields
MESH_EXTENSIONS = (".vtu", ".vtk", ".msh", ".inp", *EXODUS_SUFFIXES, ".xdmf", ".xmf", ".bdf", ".nas", ".fem")


@dataclass
class MeshResult:
    volumes: list
    report: object
    grid: object
    notes: list
    timings: dict
    mesh: object = None
    vdb_path: Path | None = None
    object_names: list = field(default_factory=list)


def mesh_steps(
    path,
    *,
    fields=None,
    resolution=128,
    voxel_size=None,
    bounds=None,
    backend="gpu",
    format_name=None,
    time_step=None,
    grid=None,
):
    """Yields (stage, done, total); returns a MeshResult (volumes named by field)."""
    if backend not in BACKENDS:
        raise VolVizError(f"backend must be one of {BACKENDS}, got {backend!r}", element="backend")
    timings, notes = {}, []
    t = time.perf_counter()
    yield "read", 0, 3
    mesh = read_fe_mesh(path, format_name=format_name, notes=notes, time_step=time_step)
    timings["read"] = time.perf_counter() - t
    fields = tuple(fields) if fields else tuple(mesh.field_names()[:1])
    if not fields:
        raise VolVizError("the mesh has no point or cell data to convert", path=path, element="fields")
    if grid is None:
        lo, hi = bounds if bounds is not None else (mesh.points.min(axis=0), mesh.points.max(axis=0))
        grid = make_grid(lo, hi, resolution=resolution, voxel_size=voxel_size)
    t = time.perf_counter()
    yield "plan", 1, 3
    plan = plan_scan(mesh, grid, fields)
    timings["plan"] = time.perf_counter() - t
    t = time.perf_counter()
    yield "scan", 2, 3
    if backend == "gpu":
        from ..gpu_shaders.gpu_context import init_gpu
        from ..gpu_shaders.scan_convert import scan_convert_gpu

        init_gpu()
        grids, active, report = scan_convert_gpu(plan)
    else:
        grids, active, report = scan_convert_cpu(plan)
    timings["scan"] = time.perf_counter() - t
    report.notes = notes + report.notes
    volumes = [
        Volume(values, grid.index_to_world, field_name=name, active=active, zeros_inside=True)
        for name, values in grids.items()
    ]
    return MeshResult(volumes, report, grid, notes, timings, mesh)


def finish_import(result: MeshResult, path, vdb_path, collection, surface: bool, preset="grey_ramp") -> MeshResult:
    path = Path(path)
    vdb_path = vdb_output_path(path, vdb_path)
    t = time.perf_counter()
    write_vdb(vdb_path, result.volumes)
    result.timings["write"] = time.perf_counter() - t
    result.vdb_path = vdb_path
    if collection is not None:
        made = []
        try:
            volume = result.volumes[0]
            made.append(object_with_default_tf(collection, vdb_path, volume, path.name.split(".")[0],
                                               preset=preset, source=path))  # fmt: skip
            g = result.grid
            made[0][SOURCE_KEY] = json.dumps(
                {
                    "path": str(path.resolve()),
                    "grid": {"origin": list(g.origin), "spacing": list(g.spacing), "shape": list(g.shape)},
                    "fields": [v.field_name for v in result.volumes],
                    "available": result.mesh.field_names(),
                }
            )
            if surface:
                made.append(_surface_object(collection, f"{made[0].name} surface", result.mesh))
        except BaseException:
            remove_objects(made)
            raise
        result.object_names = [o.name for o in made]
    return result


def _surface_object(collection, name, mesh):
    """The mesh's outer surface (faces used by exactly one cell) as a Blender mesh."""
    faces = outer_faces(mesh)
    used = np.unique(np.concatenate(faces)) if faces else np.zeros(0, np.int64)
    remap = np.full(len(mesh.points), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    data = bpy.data.meshes.new(name)
    try:
        data.from_pydata(mesh.points[used].tolist(), [], [remap[list(f)].tolist() for f in faces])
        data.update()
        obj = bpy.data.objects.new(name, data)
    except BaseException:
        bpy.data.meshes.remove(data)
        raise
    obj.display_type = "WIRE"
    collection.objects.link(obj)
    return obj


def import_fe_mesh(
    path,
    vdb_path=None,
    *,
    fields=None,
    resolution=128,
    voxel_size=None,
    bounds=None,
    backend="gpu",
    format_name=None,
    collection=None,
    surface=False,
) -> MeshResult:
    steps = mesh_steps(
        path,
        fields=fields,
        resolution=resolution,
        voxel_size=voxel_size,
        bounds=bounds,
        backend=backend,
        format_name=format_name,
    )
    return finish_import(run_steps(steps), path, vdb_path, collection, surface)


def convert_field(obj, field_name: str, backend: str = "gpu") -> MeshResult | None:
    """Show one more field of an imported mesh, converting it onto its grid first when
    needed (``fields_on_demand.add_field``: the fields already there stay)."""

    def convert(record, grid):
        return run_steps(mesh_steps(record["path"], fields=(field_name,), backend=backend, grid=grid))

    return add_field(obj, SOURCE_KEY, "mesh", field_name, convert)


_field_items = field_menu(SOURCE_KEY, "convert")


class VOLVIZ_OT_convert_mesh_field(bpy.types.Operator):
    """Show another field of this mesh volume, converting it onto the same grid first when needed"""

    bl_idname = "volviz.convert_mesh_field"
    bl_label = "Convert Mesh Field"
    bl_options = {"REGISTER", "UNDO"}
    field_name: bpy.props.EnumProperty(name="Field", description="The mesh field to show", items=_field_items)

    @classmethod
    def poll(cls, context):
        return context.object is not None and SOURCE_KEY in context.object

    def execute(self, context):
        try:
            convert_field(context.object, self.field_name)
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        return {"FINISHED"}


class VOLVIZ_OT_import_fe_mesh(SteppedOperator, ImportHelper, bpy.types.Operator):
    """Import a finite-element mesh and scan-convert its fields to a volume on the GPU (Esc cancels)"""

    bl_idname = "volviz.import_fe_mesh"
    bl_label = "Import FE Mesh (VolViz)"
    cancel_message = "Mesh import cancelled; nothing made"
    bl_options = {"REGISTER", "UNDO"}
    filename_ext = ".vtu"
    filter_glob: bpy.props.StringProperty(default=";".join(f"*{e}" for e in MESH_EXTENSIONS), options={"HIDDEN"})
    fields: bpy.props.StringProperty(
        name="Fields", description="Comma-separated point or cell data to convert (empty: the first)"
    )
    use_voxel_size: bpy.props.BoolProperty(
        name="Set Voxel Size", description="Use a voxel size instead of a resolution"
    )
    resolution: bpy.props.IntProperty(
        name="Resolution", description="Voxels along the longest side of the box", min=1, max=2048, default=128
    )
    voxel_size: bpy.props.FloatProperty(name="Voxel Size", description="World size of a voxel", min=1e-12, default=0.01)
    use_bounds: bpy.props.BoolProperty(name="Subvolume", description="Convert only inside the box below")
    bounds_min: bpy.props.FloatVectorProperty(name="Min", description="Lower corner", size=3, subtype="TRANSLATION")
    bounds_max: bpy.props.FloatVectorProperty(
        name="Max", description="Upper corner", size=3, default=(1, 1, 1), subtype="TRANSLATION"
    )
    backend: bpy.props.EnumProperty(
        name="Backend",
        description="Where to scan-convert",
        items=[("gpu", "GPU", "Compute shader passes"), ("cpu", "CPU", "The NumPy reference (slow)")],
    )
    surface: bpy.props.BoolProperty(name="Outer Surface", description="Also make the mesh's outer surface (wireframe)")

    def _start(self):
        fields = tuple(f.strip() for f in self.fields.split(",") if f.strip()) or None
        bounds = (np.array(self.bounds_min), np.array(self.bounds_max)) if self.use_bounds else None
        self._steps = mesh_steps(
            self.filepath,
            fields=fields,
            resolution=None if self.use_voxel_size else self.resolution,
            voxel_size=self.voxel_size if self.use_voxel_size else None,
            bounds=bounds,
            backend=self.backend,
        )

    def _finish(self, context, result):
        result = finish_import(result, self.filepath, None, context.collection, self.surface)
        for other in context.selected_objects:
            other.select_set(False)
        obj = bpy.data.objects[result.object_names[0]]
        obj.select_set(True)
        context.view_layer.objects.active = obj
        r = result.report.as_dict()
        self.report({"INFO"}, f"{r['cells']} cells to {result.grid.shape}: {r['active_voxels']} voxels inside")


classes = (VOLVIZ_OT_import_fe_mesh, VOLVIZ_OT_convert_mesh_field)


def menu_import(self, context):
    self.layout.operator(VOLVIZ_OT_import_fe_mesh.bl_idname, text="FE Mesh (VolViz)")
