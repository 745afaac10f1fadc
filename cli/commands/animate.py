"""``volviz animate``: key a camera move and the look (TF, iso, clip plane) over frames; save the scene."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ...core.errors import VolVizError
from ..options import add_json, add_orbit, frame_list, open_scene, vector


def add_parser(sub) -> None:
    """The subcommand's arguments."""
    animate = sub.add_parser(
        "animate", help="key a camera move and the look (TF, iso, clip plane) over frames; save the scene"
    )
    animate.add_argument("scene", help="a .blend file with VolViz volumes and a camera")
    animate.add_argument("--frames", required=True, metavar="A-B", help="the frame range the moves span")
    add_orbit(animate)
    animate.add_argument(
        "--path",
        default=None,
        metavar="CURVE|FILE",
        help="fly the camera along a curve object of the scene, or the x,y,z rows of a CSV/text file (world units), "
        "at constant speed, looking ahead",
    )
    animate.add_argument("--look-at-centre", action="store_true", help="with --path: look at the volumes' centre")
    animate.add_argument(
        "--to-view", nargs=2, default=None, metavar=("EYE", "TARGET"), help="move the camera from its view to this one"
    )
    animate.add_argument("--up", default=None, metavar="X,Y,Z", help="--to-view's up direction (default 0,0,1)")
    animate.add_argument(
        "--tf-range", nargs=4, type=float, default=None, metavar=("MIN0", "MAX0", "MIN1", "MAX1"),
        help="the TF's value range from MIN0..MAX0 on the first frame to MIN1..MAX1 on the last",
    )  # fmt: skip
    animate.add_argument(
        "--tf-presets", nargs=2, default=None, metavar=("FIRST", "LAST"), help="blend the TF from one preset to another"
    )
    animate.add_argument("--iso", nargs=2, type=float, default=None, metavar=("FIRST", "LAST"), help="the iso value")
    animate.add_argument(
        "--sweep-clip-plane",
        type=float,
        default=None,
        metavar="METRES",
        help="move each volume's clip plane this far along its normal",
    )
    animate.add_argument(
        "--time-speed",
        type=float,
        default=None,
        metavar="STEPS",
        help="play a volume movie at this many time steps a frame (0.5: slow motion, each step held two frames)",
    )
    animate.add_argument("--volume", default=None, help="the volume whose look is keyed (default: every one)")
    animate.add_argument("--out", default=None, help="the .blend to write (default: the scene itself)")
    add_json(animate)
    animate.set_defaults(func=run)


def _path_points(scene, text: str) -> np.ndarray:
    """--path: a curve object of the scene by name, or a CSV/text file of x,y,z rows."""
    import bpy

    from ...addon.bridge.keyframes import path_of_curve

    if text in bpy.data.objects:
        return path_of_curve(bpy.data.objects[text])
    path = Path(text)
    if not path.is_file():
        raise VolVizError("neither a curve object of the scene nor a file of x,y,z rows", path=text, element="--path")
    try:
        points = np.loadtxt(path, delimiter="," if path.suffix.lower() == ".csv" else None, ndmin=2)
    except ValueError as err:
        raise VolVizError(f"not a table of x,y,z numbers ({err})", path=path, element="--path") from None
    if points.shape[1] != 3 or not np.all(np.isfinite(points)):
        raise VolVizError(f"needs finite x,y,z rows, got {points.shape[1]} columns", path=path, element="--path")
    return points


def _volume_named(scene, name: str | None):
    from ...addon.bridge.scene_snapshot import volviz_objects

    volumes = volviz_objects(scene)
    if name is not None:
        volumes = [o for o in volumes if o.name == name]
        if not volumes:
            raise VolVizError(f"the scene has no VolViz volume named {name!r}", element="--volume")
    if not volumes:
        raise VolVizError("the scene has no VolViz volume", element="scene")
    return volumes


def _look_moves(args) -> bool:
    return any(
        getattr(args, m, None) is not None for m in ("tf_range", "tf_presets", "iso", "sweep_clip_plane", "time_speed")
    )


def key_moves(scene, args) -> list[str]:
    """The keyframes the options of ``animate`` (and ``render --orbit``) ask for, over
    --frames; what was keyed, in words."""
    from ...addon.bridge import keyframes
    from ...addon.bridge.scene_files import set_frame_range
    from ...core.camera import look_at

    asked = frame_list(args.frames, scene)
    first, last = asked[0], asked[-1]
    frames, keyed = (first, last), []
    moves = [m for m in ("orbit", "path", "to_view") if getattr(args, m, None) is not None]
    if len(moves) > 1:
        raise VolVizError("give one camera move: --orbit, --path or --to-view", element="command line")
    if args.orbit is not None:
        keyframes.key_orbit(scene, args.orbit, frames)
        keyed.append(f"camera: {args.orbit:g} degree turntable")
    if getattr(args, "path", None) is not None:
        keyframes.key_path(scene, _path_points(scene, args.path), frames, look_at_centre=args.look_at_centre)
        keyed.append(f"camera: along {args.path}")
    if getattr(args, "to_view", None) is not None:
        eye, target = (vector(v, "--to-view") for v in args.to_view)
        end = look_at(eye, target, vector(args.up or "0,0,1", "--up"))
        keyframes.key_between_views(scene, np.array(scene.camera.matrix_world), end, frames)
        keyed.append("camera: to the view from " + ",".join(f"{v:g}" for v in eye))
    for obj in _volume_named(scene, getattr(args, "volume", None)) if _look_moves(args) else []:
        if args.tf_range is not None:
            lo0, hi0, lo1, hi1 = args.tf_range
            keyframes.key_tf_range(obj, frames, (lo0, hi0), (lo1, hi1))
            keyed.append(f"{obj.name}: TF range")
        if args.tf_presets is not None:
            keyframes.key_preset_blend(obj, frames, *args.tf_presets)
            keyed.append(f"{obj.name}: {args.tf_presets[0]} to {args.tf_presets[1]}")
        if args.iso is not None:
            keyframes.key_iso(obj, frames, *args.iso)
            keyed.append(f"{obj.name}: iso value")
        if getattr(args, "time_speed", None) is not None:
            shown = keyframes.key_time_speed(obj, frames, args.time_speed)
            keyed.append(f"{obj.name}: {args.time_speed:g} time steps a frame (steps {shown[0]}..{shown[-1]})")
        if args.sweep_clip_plane is not None:
            plane = obj.volviz.clip_plane if obj.volviz.use_clip_plane else None
            if plane is None:
                raise VolVizError("--sweep-clip-plane moves the volume's clip plane; it has none", element=obj.name)
            keyframes.key_clip_plane(plane, frames, args.sweep_clip_plane)
            keyed.append(f"{obj.name}: clip plane swept {args.sweep_clip_plane:g} m")
    set_frame_range(scene, first, last)
    return keyed


def run(args) -> dict:
    from ...addon.bridge.scene_files import save_as

    scene = open_scene(args.scene)
    if scene.camera is None:
        raise VolVizError("the scene has no camera", path=args.scene, element="camera")
    keyed = key_moves(scene, args)
    if not keyed:
        raise VolVizError(
            "nothing to animate: give --orbit, --path, --to-view, --tf-range, --tf-presets, --iso, "
            "--sweep-clip-plane or --time-speed",
            element="command line",
        )
    out = Path(args.out or args.scene)
    save_as(out)
    print("\n".join(keyed), file=sys.stderr)
    return {
        "command": "animate",
        "inputs": {"scene": str(args.scene), "frames": [scene.frame_start, scene.frame_end]},
        "keyed": keyed,
        "outputs": {"blend": str(out)},
    }
