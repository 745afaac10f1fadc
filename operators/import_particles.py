"""Import SPH particles: read, estimate what is missing, resample the fields in
use onto a grid (GPU pass or CPU reference), write OpenVDB, make one Volume
object with a grid per field (and optionally the particles as points).

``particle_steps`` is the whole job as a generator of (stage, done, total),
so the modal operator can show progress and cancel between chunks and the
command line can draw a progress bar; ``import_particles`` is the Python API.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import bpy
import numpy as np
from bpy_extras.io_utils import ImportHelper

from ..core.errors import VolVizError
from ..core.particle_readers import PARTICLE_FORMATS, read_particles
from ..core.particle_readers.columns import parse_columns
from ..core.particles import DENSITY_FIELD
from ..core.progress import ProgressBar
from ..core.sph_deposit import (
    QUALITY_PRESETS,
    DepositSettings,
    deposit_level_cpu,
    plan_deposit,
    quality_settings,
    resample_steps,
)
from ..core.sph_estimates import DEFAULT_NEIGHBOURS, complete
from ..core.sph_grid import ResampleGrid, make_grid, support_bounds
from ..core.sph_kernels import KERNELS
from ..core.volume import Volume
from ..addon.fields_on_demand import add_field, field_menu
from .import_grid import object_with_default_tf
from ..addon.stepped_operator import SteppedOperator
from ..addon.vdb_files import vdb_output_path, write_vdb
from ..addon.volume_object import remove_objects

BACKENDS = ("gpu", "cpu")
CPU_CHUNK = 100_000
SOURCE_KEY = "volviz_particles"  # object custom property: JSON of the source and settings


@dataclass(frozen=True)
class ParticleSource:
    """Where the particles come from and how they are read (stored on the object)."""

    path: str
    format_name: str | None = None
    columns: dict = field(default_factory=dict)
    part_type: int = 0
    smoothing: str = "knn"
    neighbours: int = DEFAULT_NEIGHBOURS

    def read(self, notes: list):
        particles = read_particles(
            self.path, format_name=self.format_name, columns=self.columns, notes=notes, part_type=self.part_type
        )
        return particles


@dataclass
class ParticleResult:
    volumes: list
    report: object
    grid: ResampleGrid
    notes: list
    timings: dict
    particles: object = None
    vdb_path: Path | None = None
    object_names: list = field(default_factory=list)


def _grid_for(particles, bounds, resolution, voxel_size) -> ResampleGrid:
    lo, hi = bounds if bounds is not None else support_bounds(particles)
    return make_grid(lo, hi, resolution=resolution, voxel_size=voxel_size)


def particle_steps(
    source: ParticleSource,
    *,
    fields=(DENSITY_FIELD,),
    settings: DepositSettings | None = None,
    resolution: int | None = 128,
    voxel_size=None,
    bounds=None,
    grid: ResampleGrid | None = None,
    backend: str = "gpu",
):
    """Yields (stage, done, total); returns a ParticleResult (volumes named by field)."""
    if backend not in BACKENDS:
        raise VolVizError(f"backend must be one of {BACKENDS}, got {backend!r}", element="backend")
    settings = settings or DepositSettings()
    timings, notes = {}, []
    t = time.perf_counter()
    yield "read", 0, 1
    particles = source.read(notes)
    timings["read"] = time.perf_counter() - t
    for name in fields:
        if name != DENSITY_FIELD:
            particles.field_values(name)  # a clear error before any work for an unknown field
    t = time.perf_counter()
    yield "estimate", 0, 1
    needs_density = any(f != DENSITY_FIELD for f in fields)
    if particles.smoothing_lengths is None or (needs_density and particles.densities is None):
        particles, estimated = complete(
            particles, method=source.smoothing, neighbours=source.neighbours, kernel_name=settings.kernel
        )
        notes += estimated
    timings["estimate"] = time.perf_counter() - t
    t = time.perf_counter()
    grid = grid or _grid_for(particles, bounds, resolution, voxel_size)
    plan = plan_deposit(particles, grid, fields, settings)
    timings["plan"] = time.perf_counter() - t
    t = time.perf_counter()
    if backend == "gpu":
        from ..gpu_shaders.gpu_context import init_gpu
        from ..gpu_shaders.sph_deposit import resample_gpu_steps

        init_gpu()
        steps = resample_gpu_steps(plan)
    else:
        steps = resample_steps(plan, deposit_level_cpu, CPU_CHUNK)
    while True:
        try:
            done, total = next(steps)
        except StopIteration as finished:
            grids, report = finished.value
            break
        yield "resample", done, total
    timings["resample"] = time.perf_counter() - t
    report.notes = notes + report.notes
    volumes = [
        Volume(values, grid.index_to_world, field_name=name, units=particles.units.get(name, ""))
        for name, values in grids.items()
    ]
    return ParticleResult(volumes, report, grid, notes, timings, particles)


def run_with_progress(steps, label: str = "resample-sph", show: bool = True):
    """Run a step generator with a command-line progress bar; its return value."""
    bar = None
    try:
        while True:
            try:
                stage, done, total = next(steps)
            except StopIteration as finished:
                return finished.value
            if show and stage == "resample":
                if bar is None:
                    bar = ProgressBar(label, total).__enter__()
                bar.update(done)
    finally:
        if bar is not None:
            bar.__exit__(None, None, None)


def _source_record(source: ParticleSource, settings: DepositSettings, grid: ResampleGrid, fields, available=()) -> str:
    return json.dumps(
        {
            "path": str(Path(source.path).resolve()),
            "format": source.format_name,
            "columns": source.columns,
            "part_type": source.part_type,
            "smoothing": source.smoothing,
            "neighbours": source.neighbours,
            "kernel": settings.kernel,
            "level_h": None if math.isinf(settings.level_h) else settings.level_h,
            "subsamples": settings.subsamples,
            "box_h": settings.box_h,
            "normalize": settings.normalize,
            "min_weight": settings.min_weight,
            "grid": {"origin": list(grid.origin), "spacing": list(grid.spacing), "shape": list(grid.shape)},
            "fields": list(fields),
            "available": list(available),
        }
    )


def import_particles(
    path,
    vdb_path=None,
    *,
    format_name=None,
    columns=None,
    fields=(DENSITY_FIELD,),
    kernel_name: str = "cubic",
    resolution: int | None = 128,
    voxel_size=None,
    bounds=None,
    normalize: bool = False,
    backend: str = "gpu",
    level_h: float = DepositSettings.level_h,
    subsamples: int = DepositSettings.subsamples,
    box_h: float = DepositSettings.box_h,
    smoothing: str = "knn",
    neighbours: int = DEFAULT_NEIGHBOURS,
    collection=None,
    point_cloud: bool = False,
    preset: str = "grey_ramp",
    show_progress: bool = False,
) -> ParticleResult:
    """Resample ``path`` and write ``vdb_path`` (default: beside the input); with a
    collection, link a Volume object showing the first field (the others are grids of it).
    Nothing is made in Blender when any step fails."""
    path = Path(path)
    source = ParticleSource(str(path), format_name, dict(columns or {}), smoothing=smoothing, neighbours=neighbours)
    settings = DepositSettings(
        kernel=kernel_name,
        normalize=normalize,
        level_h=level_h if level_h else math.inf,
        subsamples=subsamples,
        box_h=box_h,
    )
    steps = particle_steps(
        source,
        fields=tuple(fields),
        settings=settings,
        resolution=resolution,
        voxel_size=voxel_size,
        bounds=bounds,
        backend=backend,
    )
    result = run_with_progress(steps, show=show_progress)
    return finish_import(result, path, vdb_path, source, settings, collection, point_cloud, preset)


def finish_import(result, path, vdb_path, source, settings, collection, point_cloud, preset) -> ParticleResult:
    path = Path(path)
    vdb_path = vdb_output_path(path, vdb_path)
    t = time.perf_counter()
    write_vdb(vdb_path, result.volumes)
    result.timings["write"] = time.perf_counter() - t
    result.vdb_path = vdb_path
    if collection is not None:
        result.object_names = _make_objects(result, path, vdb_path, source, settings, collection, point_cloud, preset)
    return result


def _make_objects(result, path, vdb_path, source, settings, collection, point_cloud, preset) -> list:
    volume = result.volumes[0]
    made = []
    try:
        obj = object_with_default_tf(collection, vdb_path, volume, path.name.split(".")[0], preset=preset, source=path)
        made.append(obj)
        obj[SOURCE_KEY] = _source_record(
            source, settings, result.grid, [v.field_name for v in result.volumes], result.particles.field_names()
        )
        if point_cloud:
            made.append(_points_object(collection, f"{obj.name} particles", result.particles))
    except BaseException:
        remove_objects(made)
        raise
    return [o.name for o in made]


def _points_object(collection, name: str, particles):
    """The particles as a vertex-only mesh with a 'radius' (= h) attribute, for context."""
    mesh = bpy.data.meshes.new(name)
    try:
        mesh.vertices.add(particles.count)
        mesh.vertices.foreach_set("co", particles.positions.astype(np.float32).ravel())
        radius = mesh.attributes.new("radius", "FLOAT", "POINT")
        radius.data.foreach_set("value", particles.smoothing_lengths.astype(np.float32))
        mesh.update()
        obj = bpy.data.objects.new(name, mesh)
    except BaseException:
        bpy.data.meshes.remove(mesh)
        raise
    collection.objects.link(obj)
    return obj


def resample_field(obj, field_name: str, backend: str = "gpu", show_progress: bool = False) -> ParticleResult:
    """Show one more field of an imported particle object, resampling it onto its grid
    first when needed (``fields_on_demand.add_field``: the fields already there stay)."""

    def convert(record, grid):
        source = ParticleSource(
            record["path"],
            record["format"],
            record["columns"],
            record["part_type"],
            record["smoothing"],
            record["neighbours"],
        )
        settings = DepositSettings(
            kernel=record["kernel"],
            level_h=record["level_h"] if record["level_h"] is not None else math.inf,
            subsamples=record["subsamples"],
            box_h=record.get("box_h", 0.0),  # volumes made before cell integrals used sub-points
            normalize=record["normalize"],
            min_weight=record["min_weight"],
        )
        steps = particle_steps(source, fields=(field_name,), settings=settings, grid=grid, backend=backend)
        return run_with_progress(steps, show=show_progress)

    return add_field(obj, SOURCE_KEY, "particle", field_name, convert)


# -- operators --------------------------------------------------------------------------------

KERNEL_ITEMS = [(k, k.replace("_", " ").title(), f"The {k} kernel (support 2h)") for k in KERNELS]


class VOLVIZ_OT_import_particles(SteppedOperator, ImportHelper, bpy.types.Operator):
    """Import SPH particles and resample them to a volume on the GPU (Esc cancels)"""

    bl_idname = "volviz.import_particles"
    bl_label = "Import SPH Particles (VolViz)"
    cancel_message = "Particle import cancelled; nothing made"
    bl_options = {"REGISTER", "UNDO"}
    filename_ext = ".csv"
    filter_glob: bpy.props.StringProperty(
        default=";".join(f"*{e}" for f in PARTICLE_FORMATS.values() for e in f.extensions), options={"HIDDEN"}
    )
    fields: bpy.props.StringProperty(
        name="Fields",
        description="Comma-separated fields to resample (density is the SPH mass density; "
        "others need per-particle densities, estimated when missing)",
        default=DENSITY_FIELD,
    )
    columns: bpy.props.StringProperty(
        name="Columns", description="Map roles to the file's names: x=COL,y=COL,z=COL,mass=COL,h=COL,density=COL"
    )
    kernel: bpy.props.EnumProperty(name="Kernel", description="SPH smoothing kernel", items=KERNEL_ITEMS)
    use_voxel_size: bpy.props.BoolProperty(
        name="Set Voxel Size", description="Use the voxel size below instead of a resolution", default=False
    )
    resolution: bpy.props.IntProperty(
        name="Resolution", description="Voxels along the longest side of the bounds", min=1, max=2048, default=128
    )
    voxel_size: bpy.props.FloatProperty(
        name="Voxel Size", description="World size of a voxel", min=1e-12, default=0.01, unit="LENGTH"
    )
    use_bounds: bpy.props.BoolProperty(
        name="Set Bounds", description="Resample inside the box below (default: every particle's whole support)"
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
    quality: bpy.props.EnumProperty(
        name="Quality",
        description="How particles are deposited: coarse levels for large ones, cell integrals below a voxel",
        items=[(key, label, text) for key, (label, text, _) in QUALITY_PRESETS.items()],
        default="default",
    )
    normalize: bpy.props.BoolProperty(
        name="Normalise Fields", description="Shepard-normalise the fields other than density (intensive quantities)"
    )
    backend: bpy.props.EnumProperty(
        name="Backend",
        description="Where to resample",
        items=[("gpu", "GPU", "Compute shader pass"), ("cpu", "CPU", "The NumPy reference (slow)")],
    )
    point_cloud: bpy.props.BoolProperty(
        name="Particles as Points", description="Also make a point object of the particles, for context"
    )

    def _start(self):
        self._source = ParticleSource(self.filepath, None, parse_columns(self.columns))
        self._settings = quality_settings(self.quality, kernel=self.kernel, normalize=self.normalize)
        fields = tuple(f.strip() for f in self.fields.split(",") if f.strip()) or (DENSITY_FIELD,)
        bounds = (np.array(self.bounds_min), np.array(self.bounds_max)) if self.use_bounds else None
        self._steps = particle_steps(
            self._source,
            fields=fields,
            settings=self._settings,
            resolution=None if self.use_voxel_size else self.resolution,
            voxel_size=self.voxel_size if self.use_voxel_size else None,
            bounds=bounds,
            backend=self.backend,
        )

    def _finish(self, context, result):
        result = finish_import(
            result,
            self.filepath,
            None,
            self._source,
            self._settings,
            context.collection,
            self.point_cloud,
            "grey_ramp",
        )
        for other in context.selected_objects:
            other.select_set(False)
        obj = bpy.data.objects[result.object_names[0]]
        obj.select_set(True)
        context.view_layer.objects.active = obj
        r = result.report.as_dict()
        self.report(
            {"INFO"},
            f"Resampled {r['particles']} particles to {result.grid.shape} "
            f"(mass on grid / total - 1 = {r['mass_error']:.2g}; {r['particles_outside']} outside)",
        )


_field_items = field_menu(SOURCE_KEY, "resample")


class VOLVIZ_OT_resample_particle_field(bpy.types.Operator):
    """Resample one more particle field onto this volume's grid and show it (fields already resampled are kept)"""

    bl_idname = "volviz.resample_particle_field"
    bl_label = "Resample Particle Field"
    bl_options = {"REGISTER", "UNDO"}
    field_name: bpy.props.EnumProperty(
        name="Field", description="The particle field to show (resampled first when it is not yet)", items=_field_items
    )

    @classmethod
    def poll(cls, context):
        obj = context.object
        return obj is not None and SOURCE_KEY in obj

    def execute(self, context):
        try:
            resample_field(context.object, self.field_name)
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        return {"FINISHED"}


classes = (VOLVIZ_OT_import_particles, VOLVIZ_OT_resample_particle_field)


def menu_import(self, context):
    self.layout.operator(VOLVIZ_OT_import_particles.bl_idname, text="SPH Particles (VolViz)")
