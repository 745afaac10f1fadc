"""``volviz study``: measure error against time for every quality knob (CSV, plots, markdown summary)."""

from __future__ import annotations

from ..options import add_json


def add_parser(sub) -> None:
    """The subcommand's arguments."""
    study = sub.add_parser(
        "study", help="measure error against time for every quality knob (CSV, plots, markdown summary)"
    )
    study.add_argument(
        "--only", default=None, help="comma-separated sweeps: preview, texture, lighting, sph, fe, cycles, mitsuba"
    )
    study.add_argument("--out", default="out/study", help="folder for the CSVs, plots, study.md and study.json")
    study.add_argument("--quick", action="store_true", help="small inputs and few points (under 2 minutes)")
    add_json(study)
    study.set_defaults(func=run)


def run(args) -> dict:
    from ..quality_study import describe_front, run_study

    result = run_study(args.out, only=args.only, quick=args.quick)
    if not args.json:
        for sweep in result["sweeps"]:
            print("\n".join(describe_front(sweep)))
    paths = result["paths"]
    return {
        "command": "study",
        "inputs": {"only": args.only, "quick": args.quick},
        "outputs": {
            "summary": paths["summary"],
            "study": paths["study"],
            **{f"{name}_csv": path for name, path in paths["csv"].items()},
            **{f"{name}_plot": path for name, path in paths["plots"].items() if path},
            **({"presets_record": result["record"]} if result["record"] else {}),
        },
        "machine": result["machine"],
        "sweeps": [s.as_dict() for s in result["sweeps"]],
        "timings": {s.name: sum(m.seconds for m in s.measurements) for s in result["sweeps"]},
    }
