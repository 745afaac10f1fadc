"""``volviz check``: render with Cycles and Mitsuba and test that they agree within noise."""

from __future__ import annotations

from ...core import defaults
from ..options import add_image_size, add_json, open_scene, set_image_size


def add_parser(sub) -> None:
    """The subcommand's arguments."""
    check = sub.add_parser("check", help="render with Cycles and Mitsuba and test that they agree within noise")
    check.add_argument("scene", help="a .blend file with one VolViz volume (scattering style) and a camera")
    check.add_argument(
        "--engine",
        default="mitsuba",
        choices=("mitsuba", "preview"),
        help="what Cycles is checked against: Mitsuba within noise, or the lit preview checked against Cycles "
        "(single scattering; RMSE over the image's range, bound 2 %%)",
    )
    check.add_argument(
        "--spp",
        type=int,
        default=defaults.CHECK_SPP,
        help=f"samples per pixel of each run (default {defaults.CHECK_SPP})",
    )
    check.add_argument(
        "--runs",
        type=int,
        default=defaults.CHECK_RUNS,
        help="independent Cycles runs (and Mitsuba's) for the noise: the fewest, with --detect "
        f"(default {defaults.CHECK_RUNS})",
    )
    check.add_argument(
        "--detect",
        type=float,
        default=defaults.CHECK_DETECT_BIAS,
        help=f"add runs until a relative bias of the image mean this large would be seen (with probability "
        f"{defaults.CHECK_DETECTION_POWER}; default {defaults.CHECK_DETECT_BIAS}: 1 %%; 0: exactly --runs); short "
        "of it after --max-runs the "
        "verdict is INCONCLUSIVE",
    )
    check.add_argument(
        "--max-runs",
        type=int,
        default=defaults.CHECK_MAX_RUNS,
        help=f"most runs per renderer (default {defaults.CHECK_MAX_RUNS})",
    )
    check.add_argument(
        "--keep-runs",
        action="store_true",
        help="also write every run's image (cycles_run_K.exr, and mitsuba_run_K.exr) into --out",
    )
    add_image_size(check)
    check.add_argument("--out", default="out/check")
    add_json(check)
    check.set_defaults(func=run)


def run(args) -> dict:
    from ...api.scene_ops import check_scene

    scene = open_scene(args.scene)
    set_image_size(scene, args)
    report = check_scene(
        scene,
        args.engine,
        args.spp,
        args.runs,
        args.out,
        detect=args.detect,
        max_runs=args.max_runs,
        keep_runs=args.keep_runs,
    )
    if args.engine == "preview":
        return report
    if not args.json:
        print(
            f"{report['verdict']}: relative difference {100 * report['relative_difference']:+.3f} %, "
            f"a bias of {100 * report['detectable_bias']:.2f} % would be seen ({report['runs']} runs at "
            f"{report['spp']} spp, {report['resolution'][0]}x{report['resolution'][1]})"
        )
    return report
