"""``volviz probe``: a field's value at points, or its profile along a line (a PNG plot with
axes and units, or a CSV), in the world coordinates VolViz places the volume at (the scene's)."""

from __future__ import annotations

import sys
from pathlib import Path

from ...core.errors import VolVizError
from ..options import add_input, add_json, read_options, vector


def add_parser(sub) -> None:
    """The subcommand's arguments."""
    probe = sub.add_parser("probe", help="a field's value at points, or its profile along a line (PNG plot or CSV)")
    add_input(probe)
    where = probe.add_mutually_exclusive_group(required=True)
    where.add_argument(
        "--at", action="append", default=None, metavar="X,Y,Z", help="a world point (repeat for several)"
    )
    where.add_argument("--line", nargs=2, default=None, metavar=("X0,Y0,Z0", "X1,Y1,Z1"), help="a segment's two ends")
    probe.add_argument(
        "--samples", type=int, default=200, help="samples along --line, both ends included (default 200)"
    )
    probe.add_argument("--out", default=None, help="--line's plot (.png) or table (.csv)")
    add_json(probe)
    probe.set_defaults(func=run)


def run(args) -> dict:
    import numpy as np

    from ...api.reading import only_field, read_volumes
    from ...core.probing import line_profile, probe
    from ...core.profile_plot import plot_profile

    volumes = read_volumes(args.input, **read_options(args))
    volume = only_field(volumes, args.input, "probe one with --field", element=None)
    report = {"command": "probe", "inputs": {"file": str(args.input), "field": volume.field_name}, "outputs": {}}
    if args.at:
        points = np.array([vector(text, "--at") for text in args.at])
        values = probe(volume, points)
        for point, value in zip(points, values, strict=True):
            shown = "outside the grid" if np.isnan(value) else f"{value:.6g} {volume.units}".rstrip()
            print(f"{volume.field_name} at ({', '.join(f'{v:g}' for v in point)}): {shown}", file=sys.stderr)
        report["values"] = [None if np.isnan(v) else float(v) for v in values]
        return report
    profile = line_profile(volume, vector(args.line[0], "--line"), vector(args.line[1], "--line"), args.samples)
    if args.out is not None:
        out = Path(args.out)
        if out.suffix.lower() == ".csv":
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(profile.csv())
        elif out.suffix.lower() == ".png":
            plot_profile(profile, out, length_unit=volume.world_unit or "m")
        else:
            raise VolVizError("a profile is written as .png (a plot) or .csv", path=out, element="--out")
        report["outputs"] = {"profile": str(out)}
    outside = int(np.isnan(profile.values).sum())
    if outside:
        print(f"note: {outside} of {args.samples} samples lie outside the grid (left empty)", file=sys.stderr)
    report["profile"] = {
        "distance": profile.distance.tolist(),
        "values": [None if np.isnan(v) else float(v) for v in profile.values],
        "units": volume.units,
    }
    return report
