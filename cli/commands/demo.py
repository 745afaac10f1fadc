"""``volviz demo``: the end-to-end slice: import, preview, Cycles, Mitsuba, report."""

from __future__ import annotations

from ..options import add_json


def add_parser(sub) -> None:
    """The subcommand's arguments."""
    demo = sub.add_parser("demo", help="the end-to-end slice: import, preview, Cycles, Mitsuba, report")
    demo.add_argument("--out", default="out/demo")
    demo.add_argument("--grid-size", type=int, default=64)
    demo.add_argument("--resolution", type=int, default=256)
    demo.add_argument("--samples", type=int, default=64)
    add_json(demo)
    demo.set_defaults(func=run)


def run(args) -> dict:
    from ..demo import run_demo

    return run_demo(args.out, grid_size=args.grid_size, resolution=args.resolution, samples=args.samples)
