"""``volviz tf``: write a preset transfer function as JSON (to edit, or for --tf)."""

from __future__ import annotations

from ..options import PRESET_HELP, PRESETS, add_json


def add_parser(sub) -> None:
    """The subcommand's arguments."""
    tf = sub.add_parser("tf", help="write a preset transfer function as JSON (to edit, or for --tf)")
    tf.add_argument("preset", choices=PRESETS, metavar="PRESET", help=PRESET_HELP)
    tf.add_argument("--out", required=True)
    tf.add_argument("--range", type=float, nargs=2, default=None, metavar=("MIN", "MAX"))
    tf.add_argument("--max-extinction", type=float, default=10.0, help="extinction at relative 1, per metre")
    tf.add_argument("--log-scale", action="store_true")
    add_json(tf)
    tf.set_defaults(func=run)


def run(args) -> dict:
    from ...api.verbs import tf as make_tf

    tf = make_tf(args.preset, range=args.range, max_extinction=args.max_extinction, log_scale=args.log_scale)
    tf.to_json(args.out)
    return {
        "command": "tf",
        "inputs": {"preset": args.preset},
        "outputs": {"tf": str(args.out)},
        "transfer_function": tf.as_dict(),
        "timings": {},
    }
