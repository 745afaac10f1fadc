"""``volviz info``: describe the grids of a file."""

from __future__ import annotations

import time
from pathlib import Path

from ..options import add_input, add_json, read_options


def add_parser(sub) -> None:
    """The subcommand's arguments."""
    info = sub.add_parser("info", help="describe the grids of a file")
    add_input(info)
    add_json(info)
    info.set_defaults(func=run)


def _several_dicom_series(args) -> list:
    """The DICOM series of a folder given to ``info`` without --series-uid, when it holds several."""
    from ...core.readers import format_for
    from ...core.readers.dicom_series import dicom_series_in

    path = Path(args.input)
    if args.series_uid or not path.is_dir() or args.format not in (None, "dicom"):
        return []
    if args.format is None and format_for(path).name != "dicom":
        return []
    found = dicom_series_in(path)
    return found if len(found) > 1 else []


def _multiscale_levels(args) -> list:
    """An OME-Zarr image's level shapes, finest first ([] for every other file)."""
    from ...core.readers import format_for
    from ...core.readers.ome_zarr import levels_of, read_ome_zarr
    from ...core.vdb_placement import is_vdb

    if is_vdb(args.input, args.format) or format_for(args.input, args.format).read is not read_ome_zarr:
        return []
    return levels_of(args.input)


def run(args) -> dict:
    from ...api.reading import read_volumes
    from ...core.value_statistics import value_statistics

    t = time.perf_counter()
    options = read_options(args)
    several = _several_dicom_series(args)
    if several:
        # A folder of several series: list them (choose one with --series-uid), read none.
        for summary in several:
            print(f"series {summary.describe()}")
        return {
            "command": "info",
            "inputs": {"file": str(args.input)},
            "outputs": {},
            "series": [summary.as_dict() for summary in several],
            "grids": [],
            "timings": {"read": time.perf_counter() - t},
        }
    volumes = read_volumes(args.input, **options, sparse=True, progress=True)  # a VDB cloud: its bricks' stats
    levels = _multiscale_levels(args)
    for k, shape in enumerate(levels):
        print(f"level {k}: {shape}")
    grids = []
    for v in volumes:
        stats = value_statistics(v)
        grids.append(
            {
                **v.stats().as_dict(),
                "source_dtype": v.source_dtype,
                "masked_voxels": v.masked_voxels,
                "robust_range": list(stats.robust_range()),
                "histogram": list(stats.histogram),
            }
        )
    return {
        "command": "info",
        "inputs": {"file": str(args.input)},
        "outputs": {},
        "grids": grids,
        **({"levels": [list(shape) for shape in levels]} if levels else {}),
        "timings": {"read": time.perf_counter() - t},
    }
