"""``volviz streamlines``: streamlines of a VDB's vector grid from seeds on a plane, a line,
points of a file or voxels above a value, written as a PLY of polylines (vertices with speed,
arc and line; edges), a CSV, or a render-ready .blend (the volume and the lines)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ...core import defaults
from ...core.errors import VolVizError
from ...core.streamlines import StreamlineSettings
from ..options import add_json, add_look, vector

OUTPUTS = (".ply", ".csv", ".blend")


def add_parser(sub) -> None:
    """The subcommand's arguments."""
    lines = sub.add_parser(
        "streamlines", help="streamlines of a VDB's vector grid (RK4, adaptive step) as a PLY, a CSV or a .blend"
    )
    lines.add_argument("input", help="the .vdb file with a vector grid (vec3s)")
    lines.add_argument("--grid", default=None, help="the vector grid (default: the file's only one)")
    seeds = lines.add_mutually_exclusive_group(required=True)
    seeds.add_argument(
        "--seed-plane",
        nargs=3,
        metavar=("X,Y,Z", "NX,NY,NZ", "HALF"),
        help="--count x --count seeds on the square of half side HALF about X,Y,Z, normal NX,NY,NZ",
    )
    seeds.add_argument(
        "--seed-line", nargs=2, metavar=("X0,Y0,Z0", "X1,Y1,Z1"), help="--count seeds from one end to the other"
    )
    seeds.add_argument("--seed-points", metavar="FILE", help="seeds from a .npy (N, 3) or a CSV of x,y,z rows")
    seeds.add_argument(
        "--seed-above", nargs=2, metavar=("FIELD", "VALUE"), help="up to --count seeds where scalar grid FIELD > VALUE"
    )
    lines.add_argument("--count", type=int, default=8, help="seeds per side (plane), along (line), at most (above)")
    lines.add_argument("--tolerance", type=float, default=1e-5, help="local error a step may make, world units")
    lines.add_argument("--step", type=float, default=None, help="first step, world length (default: a voxel)")
    lines.add_argument("--max-length", type=float, default=None, help="longest line (default: no limit)")
    lines.add_argument("--max-steps", type=int, default=2000, help="most steps a line takes (default 2000)")
    lines.add_argument("--both", action="store_true", help="trace upstream too, joined at the seed")
    lines.add_argument(
        "--backend",
        default=defaults.BACKEND,
        choices=defaults.BACKENDS,
        help="gpu: the compute pass (float32; the CPU where --tolerance needs float64); cpu: the NumPy reference",
    )
    lines.add_argument("--radius", type=float, default=None, help=".blend: tube radius (default half a voxel)")
    lines.add_argument("--radius-by-speed", action="store_true", help=".blend: thicker where the flow is faster")
    lines.add_argument("--field", default=None, help=".blend: the scalar grid the volume shows (default the first)")
    lines.add_argument("--out", required=True, help="lines.ply, lines.csv or scene.blend")
    add_look(lines)
    add_json(lines)
    lines.set_defaults(func=run)


def _unit(text: str, flag: str) -> np.ndarray:
    v = np.asarray(vector(text, flag), dtype=np.float64)
    if not np.linalg.norm(v) > 0:
        raise VolVizError(f"{flag}: the normal must not be zero", element="command line")
    return v / np.linalg.norm(v)


def plane_seeds(centre, normal, half: float, count: int) -> np.ndarray:
    """count x count points on the square of half side ``half`` about ``centre``, normal ``normal``."""
    helper = np.eye(3)[np.argmin(np.abs(normal))]
    u = np.cross(normal, helper)
    u /= np.linalg.norm(u)
    w = np.cross(normal, u)
    t = np.linspace(-half, half, count) if count > 1 else np.zeros(1)
    a, b = np.meshgrid(t, t, indexing="ij")
    return np.asarray(centre) + a.reshape(-1, 1) * u + b.reshape(-1, 1) * w


def _seeds(args, field, vdb_path):
    if args.count < 1:
        raise VolVizError(f"--count must be >= 1, got {args.count}", element="command line")
    if args.seed_plane:
        centre = np.asarray(vector(args.seed_plane[0], "--seed-plane"))
        half = float(args.seed_plane[2])
        return plane_seeds(centre, _unit(args.seed_plane[1], "--seed-plane"), half, args.count)
    if args.seed_line:
        a, b = (np.asarray(vector(t, "--seed-line")) for t in args.seed_line)
        return a + np.linspace(0.0, 1.0, args.count)[:, None] * (b - a)
    if args.seed_points:
        return _points_file(Path(args.seed_points))
    from ...addon.bridge.streamline_curves import seeds_above
    from ...addon.bridge.vdb_read import read_vdb

    return seeds_above(read_vdb(vdb_path, args.seed_above[0])[0], float(args.seed_above[1]), args.count)


def _points_file(path: Path) -> np.ndarray:
    if not path.is_file():
        raise VolVizError("file not found", path=path, element="--seed-points")
    try:
        points = np.load(path) if path.suffix.lower() == ".npy" else np.loadtxt(path, delimiter=",", ndmin=2)
    except ValueError as err:
        raise VolVizError(f"not a table of x,y,z rows ({err})", path=path, element="--seed-points") from None
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or not np.all(np.isfinite(points)):
        raise VolVizError(
            f"seeds are (N, 3) finite points, got shape {points.shape}", path=path, element="--seed-points"
        )
    return points


def write_ply(path: Path, lines, scalars=None) -> Path:
    """Polylines as PLY: vertices (x, y, z, speed, arc, line and each of ``scalars``) and edges
    (vertex1, vertex2), the elements the PLY format names for line segments; binary
    little-endian."""
    scalars = scalars or {}
    points = np.concatenate([line.points for line in lines])
    n = len(points)
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("speed", "<f4"), ("arc", "<f4"), ("line", "<i4")]
    vertex = np.empty(n, dtype=fields + [(name, "<f4") for name in scalars])
    vertex["x"], vertex["y"], vertex["z"] = points.T
    vertex["speed"] = np.concatenate([line.speed for line in lines])
    vertex["arc"] = np.concatenate([line.arc for line in lines])
    vertex["line"] = np.concatenate([np.full(len(line.points), k) for k, line in enumerate(lines)])
    for name, values in scalars.items():
        vertex[name] = values
    starts = np.cumsum([0, *[len(line.points) for line in lines]])[:-1]
    edges = np.concatenate(
        [
            np.stack([s + np.arange(len(line.points) - 1), s + np.arange(1, len(line.points))], axis=1)
            for s, line in zip(starts, lines, strict=True)
        ]
    ).astype("<i4")
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment VolViz streamlines\n"
        f"element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
        "property float speed\nproperty float arc\nproperty int line\n"
        + "".join(f"property float {name}\n" for name in scalars)
        + f"element edge {len(edges)}\nproperty int vertex1\nproperty int vertex2\nend_header\n"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as handle:
        handle.write(header.encode("ascii"))
        handle.write(vertex.tobytes())
        handle.write(edges.tobytes())
    return path


def write_csv(path: Path, lines, scalars=None) -> Path:
    """A row a point: line, x, y, z, speed, arc and each of ``scalars``."""
    scalars = scalars or {}
    rows = np.concatenate(
        [
            np.column_stack([np.full(len(line.points), k), line.points, line.speed, line.arc])
            for k, line in enumerate(lines)
        ]
    )
    if scalars:
        rows = np.column_stack([rows, *scalars.values()])
    path.parent.mkdir(parents=True, exist_ok=True)
    header = ",".join(["line", "x", "y", "z", "speed", "arc", *scalars])
    np.savetxt(path, rows, delimiter=",", header=header, comments="", fmt="%.9g")
    return path


def run(args) -> dict:
    from ...addon.bridge.resample_passes import streamline_pass
    from ...addon.bridge.streamline_curves import LineLook, scalars_along, vector_grid_of
    from ...core.progress import run_with_progress
    from ...core.streamlines import joined_both_ways, reversed_field

    out = Path(args.out)
    if out.suffix.lower() not in OUTPUTS:
        raise VolVizError(f"streamlines are written as {', '.join(OUTPUTS)}", path=out, element="--out")
    vdb_path = Path(args.input)
    field = vector_grid_of(vdb_path, args.grid)
    voxel = min(field.voxel_size)
    settings = StreamlineSettings.on_grid(
        field, tolerance=args.tolerance, step=args.step, max_length=args.max_length, max_steps=args.max_steps
    )
    seeds = _seeds(args, field, vdb_path)
    notes = []
    trace_steps = streamline_pass(args.backend, notes)
    lines = run_with_progress(trace_steps(field, seeds, settings), "streamlines")
    if args.both:
        behind = run_with_progress(trace_steps(reversed_field(field), seeds, settings), "streamlines upstream")
        lines = joined_both_ways(lines, behind)
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    lines = [line for line in lines if len(line.points) >= 2]
    if not lines:
        raise VolVizError("no streamline has two points (every seed is outside the field or at rest)", path=vdb_path)
    report = {
        "command": "streamlines",
        "inputs": {"file": str(vdb_path), "grid": field.field_name, "seeds": len(seeds), "backend": args.backend},
        "notes": notes,
        "lines": len(lines),
        "points": int(sum(len(line.points) for line in lines)),
        "ends": {reason: sum(line.end == reason for line in lines) for reason in sorted({line.end for line in lines})},
        "outputs": {},
    }
    scalars = scalars_along(vdb_path, lines)
    report["scalars"] = list(scalars)
    if out.suffix.lower() == ".ply":
        report["outputs"]["ply"] = str(write_ply(out, lines, scalars))
    elif out.suffix.lower() == ".csv":
        report["outputs"]["csv"] = str(write_csv(out, lines, scalars))
    else:
        report["outputs"].update(
            _blend(
                args,
                vdb_path,
                lines,
                LineLook(radius=args.radius or 0.5 * voxel, by_speed=args.radius_by_speed),
                {"command": "volviz streamlines", **report["inputs"], "tolerance": settings.tolerance},
                scalars,
            )
        )
    print(f"{report['lines']} streamlines, {report['points']} points, ends {report['ends']}", file=sys.stderr)
    return report


def _blend(args, vdb_path: Path, lines, look, record: dict, scalars: dict) -> dict:
    """The volume (its --field) and the lines in a render-ready scene saved as --out."""
    import bpy

    from ...addon.bridge.import_grid import import_grid
    from ...addon.bridge.scene_setup import reset_to_empty_scene
    from ...addon.bridge.streamline_curves import make_streamlines_object
    from ...addon.bridge.volume_object import remove_objects
    from ..options import save_scene

    scene = reset_to_empty_scene()
    result = import_grid(vdb_path, collection=scene.collection)  # linked where it is, a volume per scalar grid
    shown = [n for n, v in zip(result.object_names, result.volumes, strict=True) if args.field in (None, v.field_name)]
    if not shown:
        remove_objects([bpy.data.objects[n] for n in result.object_names])
        fields = ", ".join(v.field_name for v in result.volumes)
        raise VolVizError(f"no scalar grid {args.field!r} (has {fields})", path=vdb_path, element="--field")
    remove_objects([bpy.data.objects[n] for n in result.object_names if n != shown[0]])
    volume = bpy.data.objects[shown[0]]
    record = {**record, "volume": volume.name}
    made = make_streamlines_object(
        scene.collection,
        f"{volume.name} streamlines",
        lines,
        look,
        volume.matrix_world.copy(),
        record,
        scalars,
    )
    args.blend = args.out
    save_scene(scene, args)
    return {"blend": str(args.out), "objects": [volume.name, made.name]}
