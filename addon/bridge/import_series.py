"""Volume movies: bake a time series of grids, particles or meshes to a numbered
OpenVDB sequence (each step converted once, cached by its input's content and
the settings), and make the Blender Volume sequence Cycles renders.

The bake folder holds ``NAME_0001.vdb``, ``NAME_0002.vdb``, ... (Blender's
sequence numbering: step k is file k + 1) and ``bake.json``: per step the
source, its SHA-256 and the settings' digest. A step is converted again only
when its input's content or the settings changed; every file is written to a
temporary name and renamed, so an interrupted bake never leaves a half file.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...core import defaults
from ...core.bake_options import BakeOptions
from ...core.errors import VolVizError
from ...core.file_kinds import KINDS, kind_of
from ...core.progress import run_with_progress
from ...core.time_series import find_series
from ...core.volume import Volume
from .import_grid import object_with_default_tf
from .step_conversion import convert_and_write
from .vdb_read import read_vdb
from .vdb_write import write_vdb
from .volume_object import remove_objects

MANIFEST = "bake.json"


@dataclass
class BakeResult:
    files: list
    converted: list = field(default_factory=list)  # step indices converted in this bake
    cached: list = field(default_factory=list)  # step indices whose file was up to date
    times: list = field(default_factory=list)  # physical time of each step
    corners: list = field(default_factory=list)  # (8, 3) world corners of each step's grids, bounding them all
    timings: dict = field(default_factory=dict)
    stride: int = 1  # frames per step: the files between steps are interpolated


def series_stem(path) -> str:
    """The name a series' baked files share: its first file's, without the step number."""
    return Path(path).name.split(".")[0].rstrip("0123456789_-.") or "volume"


def file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def bake_steps(
    source,
    out_dir,
    *,
    name: str | None = None,
    kind: str | None = None,
    options: BakeOptions | None = None,
    client=None,
    stride: int = 1,
):
    """Yields (done, total) per step; returns a BakeResult. ``client``: a Dask distributed
    client that converts the steps to do in parallel, one task each (``dask_bake``).
    ``stride``: frames per step; above 1, each step is followed by ``stride - 1`` frames
    interpolated linearly towards the next (slow motion that Cycles renders too)."""
    if int(stride) < 1:
        raise VolVizError(f"stride must be >= 1 frame per step, got {stride}", element="--stride")
    stride = int(stride)
    series = find_series(source)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    kind = kind or kind_of(series[0].path)
    if kind not in KINDS:
        raise VolVizError(f"kind must be one of {KINDS}", element="kind")
    options = options or BakeOptions()
    settings_digest = options.digest(kind)
    stem = name or series_stem(series[0].path)
    manifest_path = out_dir / MANIFEST
    manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {"steps": {}}
    frames_stride = manifest.get("stride")  # of the in-between frames on disk, None if unknown
    result = BakeResult([], times=[s.time for s in series.steps])
    t0 = time.perf_counter()
    targets = {step.index: out_dir / f"{stem}_{step.index * stride + 1:04d}.vdb" for step in series.steps}
    digests, todo = {}, []
    for step in series.steps:
        digest = digests[step.index] = file_digest(step.path)
        entry = manifest["steps"].get(str(step.index))
        up_to_date = (
            entry is not None
            and entry.get("sha256") == digest
            and entry.get("settings") == settings_digest
            and entry.get("part") == step.part
            and "corners" in entry
            and entry.get("file") == targets[step.index].name  # another stride moves the steps
            and targets[step.index].is_file()
        )
        (result.cached if up_to_date else todo).append(step)
    by_index = {step.index: step for step in series.steps}

    def record(index: int, corners) -> None:
        step = by_index[index]
        manifest["steps"][str(index)] = {
            "source": str(step.path),
            "sha256": digests[index],
            "settings": settings_digest,
            "time": step.time,
            "part": step.part,
            "file": targets[index].name,
            "corners": corners,
        }
        manifest.pop("stride", None)  # the in-between frames are stale until this bake ends
        _write_json(manifest_path, manifest)
        result.converted.append(index)

    result.cached = [step.index for step in result.cached]
    done = len(result.cached)
    if done:
        yield done, len(series)
    if client is None:
        for step in todo:
            record(step.index, convert_and_write(step.path, kind, options, stem, step.part, targets[step.index]))
            done += 1
            yield done, len(series)
    else:
        from .dask_bake import run_tasks

        tasks = [(s.index, (str(s.path), kind, options, stem, s.part, str(targets[s.index]))) for s in todo]
        for index, outcome in run_tasks(client, tasks):
            record(index, outcome["corners"])
            done += 1
            yield done, len(series)
    result.converted.sort()
    result.files = [targets[step.index] for step in series.steps]
    result.corners = [np.asarray(manifest["steps"][str(step.index)]["corners"]) for step in series.steps]
    if stride > 1:
        # A pair's in-between frames are up to date when neither step changed and the last
        # complete bake had this stride (and they are all there).
        cached = set(result.cached) if frames_stride == stride else set()
        _interpolate_frames(result, series.steps, targets, stride, stem, keep=lambda a, b: {a, b} <= cached)
        result.stride = stride
    if manifest.get("stride") != stride:
        manifest["stride"] = stride
        _write_json(manifest_path, manifest)
    result.timings["bake"] = time.perf_counter() - t0
    return result


def _interpolate_frames(result: BakeResult, steps, targets: dict, stride: int, stem: str, keep) -> None:
    """Write the frames between each pair of steps, (1 - w) A + w B for w = j / stride, and
    splice them into the result (files, times, corners) in frame order. ``keep(a, b)``:
    the pair of step indices' frames on disk are up to date (written only if one is missing)."""
    files, times, corners = [], [], []
    read = {}  # step index -> its volumes: each step read once, and only for pairs to write

    def volumes_of(step):
        if step.index not in read:
            read[step.index] = read_vdb(targets[step.index])
        return read[step.index]

    for a, b in zip(steps, steps[1:], strict=False):
        between = [targets[a.index].with_name(f"{stem}_{a.index * stride + 1 + j:04d}.vdb") for j in range(1, stride)]
        files.append(targets[a.index])
        times.append(a.time)
        corners.append(result.corners[a.index])
        for j, target in enumerate(between, start=1):
            w = j / stride
            files.append(target)
            times.append((1.0 - w) * a.time + w * b.time)
            corners.append(result.corners[a.index])
        if keep(a.index, b.index) and all(t.is_file() for t in between):
            continue
        first, second = volumes_of(a), volumes_of(b)
        for old in set(read) - {a.index, b.index}:
            del read[old]
        for va, vb in zip(first, second, strict=True):
            if not va.same_grid(vb):
                raise VolVizError(
                    "interpolating between steps needs the same grid at every step (give --bounds and a "
                    "--resolution or --voxel-size)",
                    path=targets[b.index],
                    element=va.field_name,
                )
        for j, target in enumerate(between, start=1):
            w = j / stride
            write_vdb(
                target,
                [
                    Volume(va.blended(vb, w), va.index_to_world, va.field_name, va.units)
                    for va, vb in zip(first, second, strict=True)
                ],
            )
    files.append(targets[steps[-1].index])
    times.append(steps[-1].time)
    corners.append(result.corners[steps[-1].index])
    result.files, result.times, result.corners = files, times, corners


def _write_json(path: Path, data) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


def bake_series(
    source,
    out_dir,
    *,
    name=None,
    kind=None,
    options: BakeOptions | None = None,
    show_progress=False,
    client=None,
    stride: int = 1,
) -> BakeResult:
    """Bake to the end (``bake_steps``), with a progress bar on stderr when asked."""
    steps = bake_steps(source, out_dir, name=name, kind=kind, options=options, client=client, stride=stride)
    return run_with_progress(steps, "bake", show=show_progress)


def make_volume_sequences(collection, result: BakeResult, *, frame_start: int = 1, preset: str = defaults.PRESET):
    """The Volume objects of a bake (``make_volume_sequence``): one per channel where its files
    hold a microscope's channels (each in its colour, adding up in the preview, as an import
    of one step makes them), else one of its first field. All or none."""
    if not result.files:
        raise VolVizError("the bake made no files", element="series")
    first = read_vdb(result.files[0])
    channels = [v for v in first if v.channel >= 0]
    stem = result.files[0].name.rsplit("_", 1)[0]
    made = []
    try:
        for volume in channels or first[:1]:
            name = f"{stem}_{volume.field_name}" if channels else stem
            obj = make_volume_sequence(
                collection, result, frame_start=frame_start, field_name=volume.field_name, preset=preset, name=name
            )
            obj.volviz.additive = bool(channels)
            made.append(obj)
    except BaseException:
        remove_objects(made)
        raise
    return made


def make_volume_sequence(
    collection,
    result: BakeResult,
    *,
    frame_start: int = 1,
    field_name: str | None = None,
    preset: str = defaults.PRESET,
    name: str | None = None,
):
    """A Volume object playing the baked files (``field_name``'s grid, default the first),
    step k at frame ``frame_start + k``, with a transfer function over the first step's range;
    the steps' physical times are kept on the object (``volviz_times``)."""
    if not result.files:
        raise VolVizError("the bake made no files", element="series")
    first = read_vdb(result.files[0], field_name)[0]
    obj = object_with_default_tf(
        collection,
        result.files[0],
        first,
        name or result.files[0].name.rsplit("_", 1)[0],
        preset=preset,
        source=result.files[0].parent,
    )
    data = obj.data
    data.is_sequence = True
    data.frame_start = frame_start
    data.frame_duration = len(result.files)
    data.frame_offset = 0
    data.sequence_mode = "CLIP"
    obj["volviz_times"] = [float(t) for t in result.times]
    if result.stride > 1:
        obj["volviz_stride"] = result.stride  # the preview may blend the steps itself
    return obj
