"""``volviz resample-sph``: resample SPH particles to an OpenVDB volume (GPU pass or CPU)."""

from __future__ import annotations

import sys
from pathlib import Path

from ...core import defaults
from ...core.errors import OptionError
from ...core.sph_deposit import MAX_BOX_H, QUALITY_PRESETS, DepositSettings
from ...core.sph_estimates import DEFAULT_NEIGHBOURS, SMOOTHING_METHODS
from ..options import KERNEL_NAMES, add_json, add_look, blend_scene, literal, save_scene


def add_parser(sub) -> None:
    """The subcommand's arguments."""
    sph = sub.add_parser("resample-sph", help="resample SPH particles to an OpenVDB volume (GPU pass or CPU)")
    sph.add_argument(
        "input", type=Path, help="a particle file: .csv/.tsv, .npz, .hdf5 (SWIFT, Gadget), .vtu/.vtk/.vtp, .ply"
    )
    sph.add_argument("--out", required=True, help="the .vdb file to write (one grid per field)")
    sph.add_argument("--blend", default=None, help="also save a render-ready scene with the volume here")
    sph.add_argument(
        "--log-scale",
        action="store_true",
        help="the --blend volume's TF over log10 of the density (its positive values)",
    )
    add_look(sph)
    sph.add_argument("--format", default=None, help="particle format (default: from the extension)")
    size = sph.add_mutually_exclusive_group()
    size.add_argument(
        "--resolution", type=int, default=None, help=f"voxels along the longest side (default {defaults.RESOLUTION})"
    )
    size.add_argument(
        "--voxel-size", type=float, nargs="+", default=None, metavar="S", help="voxel size (1 or 3 values)"
    )
    sph.add_argument("--columns", default=None, help="role=NAME,...: x, y, z, position, mass, h, density")
    sph.add_argument("--bounds", default=None, help="x0,y0,z0,x1,y1,z1 (default: every particle's whole support)")
    sph.add_argument("--kernel", default=DepositSettings.kernel, choices=sorted(KERNEL_NAMES))
    sph.add_argument("--fields", default="density", help="comma-separated fields (default: density)")
    sph.add_argument(
        "--vectors",
        default="",
        help="comma-separated particle vectors kept as vectors (e.g. velocity): the mass-weighted mean per voxel, "
        "a Vec3s grid beside NAME_magnitude",
    )
    sph.add_argument("--normalize", action="store_true", help="Shepard-normalise the fields other than density")
    sph.add_argument(
        "--min-weight",
        type=float,
        default=DepositSettings.min_weight,
        help="Shepard weight below which a voxel is empty",
    )
    sph.add_argument("--backend", default=defaults.BACKEND, choices=defaults.BACKENDS)
    sph.add_argument("--part-type", type=int, default=0, help="HDF5 snapshots: the PartType group (default 0, gas)")
    sph.add_argument(
        "--smoothing", default=SMOOTHING_METHODS[0], choices=SMOOTHING_METHODS, help="how to estimate missing h"
    )
    sph.add_argument(
        "--neighbours",
        type=int,
        default=DEFAULT_NEIGHBOURS,
        help=f"neighbours for estimated h (default {DEFAULT_NEIGHBOURS})",
    )
    sph.add_argument(
        "--quality",
        default="default",
        choices=list(QUALITY_PRESETS),
        help="deposit preset: " + "; ".join(f"{k}: {literal(text)}" for k, (_, text, _) in QUALITY_PRESETS.items()),
    )
    sph.add_argument(
        "--level-h",
        type=float,
        default=None,
        help="h in voxels above which particles deposit on coarser grids "
        f"(0: never; default {DepositSettings.level_h:g}, or the --quality preset's)",
    )
    sph.add_argument(
        "--box-h",
        type=float,
        default=None,
        help="h in voxels below which a particle deposits its kernel's (separable) cell integrals "
        f"(0: never, sub-points instead; at most {MAX_BOX_H:g}; default {DepositSettings.box_h:g})",
    )
    sph.add_argument(
        "--subsamples",
        type=int,
        default=None,
        help="most sub-points per axis for particles below a voxel when --box-h 0",
    )
    sph.add_argument(
        "--memory-budget",
        default=None,
        metavar="SIZE",
        help="read the snapshot out of core within SIZE of memory (e.g. 4G): HDF5 snapshots larger than memory, "
        "read in slices, binned to tiles on disk and deposited a tile at a time into a sparse VDB (smoothing "
        "lengths must be in the file)",
    )
    cluster = sph.add_mutually_exclusive_group()
    cluster.add_argument(
        "--workers", type=int, default=None, help="with --memory-budget: deposit the tiles on a local Dask cluster"
    )
    cluster.add_argument(
        "--scheduler", default=None, help="with --memory-budget: deposit the tiles on this Dask scheduler's workers"
    )
    add_json(sph)
    sph.set_defaults(func=run)


def run(args) -> dict:
    from ...addon.bridge.import_particles import finish_particle_import
    from ...api.resample import resample_particles, sph_settings, sph_source
    from ...core.particle_readers.columns import parse_columns
    from ...core.sph_grid import parse_bounds

    fields = tuple(f.strip() for f in args.fields.split(",") if f.strip())
    vectors = tuple(f.strip() for f in args.vectors.split(",") if f.strip())
    source = sph_source(
        args.input,
        format=args.format,
        columns=parse_columns(args.columns),
        part_type=args.part_type,
        smoothing=args.smoothing,
        neighbours=args.neighbours,
    )
    settings = sph_settings(
        args.quality,
        kernel=args.kernel,
        normalize=args.normalize,
        min_weight=args.min_weight,
        level_h=args.level_h,
        box_h=args.box_h,
        subsamples=args.subsamples,
    )
    if args.memory_budget is not None:
        return _run_out_of_core(args, source, settings, fields, vectors)
    if args.workers is not None or args.scheduler is not None:
        raise OptionError("--workers and --scheduler spread an out-of-core deposit: give --memory-budget too",
                          element="command line")  # fmt: skip
    result = resample_particles(
        source,
        settings,
        fields=fields,
        vectors=vectors,
        resolution=args.resolution,
        voxel_size=args.voxel_size,
        bounds=parse_bounds(args.bounds) if args.bounds else None,
        backend=args.backend,
    )
    scene = blend_scene(args)
    result = finish_particle_import(
        result,
        path=args.input,
        source=source,
        settings=settings,
        vdb_path=args.out,
        collection=scene.collection if scene else None,
        log_scale=args.log_scale,
    )
    outputs = {"vdb": str(result.vdb_path)}
    if scene is not None:
        save_scene(scene, args)
        outputs.update(blend=str(args.blend), objects=result.object_names)
    report = result.report.as_dict()
    for note in report["notes"]:
        print(f"note: {note}", file=sys.stderr)
    print(
        f"mass on grid / total - 1 = {report['mass_error']:.3g}; {report['particles_outside']} particles outside",
        file=sys.stderr,
    )
    return {
        "command": "resample-sph",
        "inputs": {
            "file": str(args.input),
            "fields": list(fields),
            "vectors": list(vectors),
            "kernel": args.kernel,
            "backend": args.backend,
            "quality": args.quality,
            "box_h": settings.box_h,
            "level_h": None if settings.level_h == float("inf") else settings.level_h,
            "subsamples": settings.subsamples,
        },
        "outputs": outputs,
        "grid": {
            "origin": list(result.grid.origin),
            "voxel_size": list(result.grid.spacing),
            "shape": list(result.grid.shape),
        },
        "grids": [v.stats().as_dict() for v in result.volumes],
        "report": report,
        "timings": result.timings,
    }


def _run_out_of_core(args, source, settings, fields, vectors) -> dict:
    """``--memory-budget``: the out-of-core deposit into a sparse VDB, linked into --blend's scene."""
    from ...addon.bridge.particles_out_of_core import link_out_of_core, resample_out_of_core
    from ...api.resample import grid_size
    from ...core.sph_grid import parse_bounds
    from ...core.sph_out_of_core import parse_budget

    resolution, voxel_size = grid_size(args.resolution, args.voxel_size)
    result, vdb_path = resample_out_of_core(
        source,
        parse_budget(args.memory_budget),
        args.out,
        backend=args.backend,
        fields=fields,
        vectors=vectors,
        settings=settings,
        resolution=resolution,
        voxel_size=voxel_size,
        bounds=parse_bounds(args.bounds) if args.bounds else None,
        show_progress=True,
        workers=args.workers,
        scheduler=args.scheduler,
    )
    outputs = {"vdb": str(vdb_path)}
    scene = blend_scene(args)
    if scene is not None:
        name = args.input.name.split(".")[0]
        obj = link_out_of_core(result, vdb_path, scene.collection, name, args.input, args.log_scale)
        save_scene(scene, args)
        outputs.update(blend=str(args.blend), objects=[obj.name])
    report = result.report.as_dict()
    for note in report["notes"]:
        print(f"note: {note}", file=sys.stderr)
    return {
        "command": "resample-sph",
        "inputs": {"file": str(args.input), "fields": list(fields), "vectors": list(vectors), "kernel": args.kernel,
                   "backend": args.backend, "quality": args.quality, "memory_budget": parse_budget(args.memory_budget)},
        "outputs": outputs,
        "grid": {"origin": list(result.grid.origin), "voxel_size": list(result.grid.spacing),
                 "shape": list(result.grid.shape)},
        "out_of_core": {"tile": result.tiling.tile, "apron": result.tiling.pad, "planned_bytes": result.planned_bytes},
        "report": report,
        "timings": result.timings,
    }  # fmt: skip
