"""``volviz resample-fe``: scan-convert a finite-element mesh to an OpenVDB volume (GPU or CPU)."""

from __future__ import annotations

import sys
from pathlib import Path

from ...core import defaults
from ..options import add_json, add_look, blend_scene, save_scene


def add_parser(sub) -> None:
    """The subcommand's arguments."""
    fe = sub.add_parser("resample-fe", help="scan-convert a finite-element mesh to an OpenVDB volume (GPU or CPU)")
    fe.add_argument(
        "input",
        type=Path,
        help="a volume mesh: Exodus II (.exo, .e) or what meshio reads (.vtu, .vtk, .msh, .inp, .xdmf, .bdf, ...)",
    )
    fe.add_argument("--out", required=True, help="the .vdb file to write (one grid per field)")
    fe.add_argument("--blend", default=None, help="also save a render-ready scene with the volume here")
    add_look(fe)
    fe.add_argument("--format", default=None, help="meshio file format (default: from the extension)")
    fe_size = fe.add_mutually_exclusive_group()
    fe_size.add_argument(
        "--resolution", type=int, default=None, help=f"voxels along the longest side (default {defaults.RESOLUTION})"
    )
    fe_size.add_argument("--voxel-size", type=float, nargs="+", default=None, metavar="S", help="voxel size (1 or 3)")
    fe.add_argument("--bounds", default=None, help="x0,y0,z0,x1,y1,z1: convert only this box (default: the mesh's)")
    fe.add_argument("--fields", default=None, help="comma-separated point/cell data (default: the first)")
    fe.add_argument(
        "--vectors",
        default="",
        help="comma-separated point/cell vectors kept as vectors: a Vec3s grid beside NAME_magnitude",
    )
    fe.add_argument("--backend", default=defaults.BACKEND, choices=defaults.BACKENDS)
    fe.add_argument(
        "--time-step", type=int, default=None, metavar="K", help="XDMF/Exodus time series: step K, from 0 (default 0)"
    )
    add_json(fe)
    fe.set_defaults(func=run)


def run(args) -> dict:
    from ...addon.bridge.import_mesh import finish_mesh_import
    from ...api.resample import resample_mesh
    from ...core.sph_grid import parse_bounds

    fields = tuple(f.strip() for f in args.fields.split(",") if f.strip()) if args.fields else None
    vectors = tuple(f.strip() for f in args.vectors.split(",") if f.strip())
    result = resample_mesh(
        args.input,
        fields=fields,
        vectors=vectors,
        resolution=args.resolution,
        voxel_size=args.voxel_size,
        bounds=parse_bounds(args.bounds) if args.bounds else None,
        backend=args.backend,
        format=args.format,
        time_step=args.time_step,
    )
    scene = blend_scene(args)
    result = finish_mesh_import(
        result, path=args.input, vdb_path=args.out, collection=scene.collection if scene else None
    )
    outputs = {"vdb": str(result.vdb_path)}
    if scene is not None:
        save_scene(scene, args)
        outputs.update(blend=str(args.blend), objects=result.object_names)
    report = result.report.as_dict()
    for note in report["notes"]:
        print(f"note: {note}", file=sys.stderr)
    return {
        "command": "resample-fe",
        "inputs": {
            "file": str(args.input),
            "fields": [v.field_name for v in result.volumes],
            "backend": args.backend,
            "time_step": args.time_step,
        },
        "outputs": outputs,
        "grid": {
            "origin": list(result.grid.origin),
            "voxel_size": list(result.grid.spacing),
            "shape": list(result.grid.shape),
        },
        "grids": [{**v.stats().as_dict(), "active_voxels": report["active_voxels"]} for v in result.volumes],
        "report": report,
        "timings": result.timings,
    }
