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

from ..core.errors import VolVizError
from ..core.exodus import EXODUS_SUFFIXES
from ..core.progress import ProgressBar
from ..core.time_series import find_series
from .vdb_files import write_vdb

KINDS = ("grid", "particles", "mesh")
PARTICLE_SUFFIXES = (".csv", ".tsv", ".txt", ".hdf5", ".h5", ".hdf", ".vtp", ".ply")
MESH_SUFFIXES = (".vtu", ".msh", ".inp", *EXODUS_SUFFIXES, ".xdmf", ".xmf", ".bdf", ".nas")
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


def kind_of(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix in PARTICLE_SUFFIXES:
        return "particles"
    if suffix in MESH_SUFFIXES:
        return "mesh"
    return "grid"


def file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def convert_step(path: Path, kind: str, options: dict, series_name: str = "volume", part=None) -> list:
    """The Volumes of one step. Grids named after their file (single-array formats) take
    the series' name, so every step has the same grid names."""
    fields = options.get("fields")
    if kind == "grid":
        import dataclasses

        from ..operators.import_grid import read_volumes

        stem = path.name.split(".")[0]
        volumes = [
            dataclasses.replace(v, field_name=series_name) if v.field_name in (stem, path.stem) else v
            for v in read_volumes(path)
        ]
        if fields:
            volumes = [v for v in volumes if v.field_name in fields]
            if not volumes:
                raise VolVizError(f"none of the fields {list(fields)}", path=path, element="fields")
        return volumes
    grid_options = {
        "resolution": None if options.get("voxel_size") else options.get("resolution", 128),
        "voxel_size": options.get("voxel_size"),
        "bounds": options.get("bounds"),
    }
    if kind == "particles":
        from ..core.sph_deposit import DepositSettings
        from ..operators.import_particles import ParticleSource, particle_steps, run_with_progress

        steps = particle_steps(
            ParticleSource(str(path)),
            fields=tuple(fields or ("density",)),
            settings=DepositSettings(kernel=options.get("kernel", "cubic"), normalize=options.get("normalize", False)),
            backend=options.get("backend", "gpu"),
            **grid_options,
        )
        return run_with_progress(steps, show=False).volumes
    from ..core.progress import run_steps
    from ..operators.import_mesh import mesh_steps

    steps = mesh_steps(path, fields=fields, backend=options.get("backend", "gpu"), time_step=part, **grid_options)
    return run_steps(steps).volumes


def bake_steps(source, out_dir, *, name: str | None = None, kind: str | None = None, options: dict | None = None,
               client=None, stride: int = 1):  # fmt: skip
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
    options = dict(options or {})
    settings = json.dumps({"kind": kind, **options}, sort_keys=True, default=str)
    settings_digest = hashlib.sha256(settings.encode()).hexdigest()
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
    from ..core.volume import Volume
    from .vdb_files import read_vdb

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
            write_vdb(target, [Volume(va.blended(vb, w), va.index_to_world, va.field_name, va.units)
                               for va, vb in zip(first, second, strict=True)])  # fmt: skip
    files.append(targets[steps[-1].index])
    times.append(steps[-1].time)
    corners.append(result.corners[steps[-1].index])
    result.files, result.times, result.corners = files, times, corners


def convert_and_write(path, kind: str, options: dict, stem: str, part, target) -> list:
    """Convert one step and write its VDB atomically (temp + rename); the box corners the
    manifest records. The serial bake and each Dask task run this."""
    volumes = convert_step(Path(path), kind, options, stem, part)
    write_vdb(target, volumes)
    return box_corners(volumes)


def box_corners(volumes) -> list:
    """The 8 corners of the axis-aligned box around every volume of a step (for framing)."""
    points = np.concatenate([v.world_corners() for v in volumes])
    lo, hi = points.min(axis=0), points.max(axis=0)
    return [[(lo, hi)[a][0], (lo, hi)[b][1], (lo, hi)[c][2]] for a in (0, 1) for b in (0, 1) for c in (0, 1)]


def _write_json(path: Path, data) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


def bake_series(source, out_dir, *, name=None, kind=None, options=None, show_progress=False, client=None,
                stride: int = 1) -> BakeResult:  # fmt: skip
    steps = bake_steps(source, out_dir, name=name, kind=kind, options=options, client=client, stride=stride)
    bar = None
    try:
        while True:
            try:
                done, total = next(steps)
            except StopIteration as finished:
                return finished.value
            if show_progress:
                if bar is None:
                    bar = ProgressBar("bake", total).__enter__()
                bar.update(done)
    finally:
        if bar is not None:
            bar.__exit__(None, None, None)


def make_volume_sequence(collection, result: BakeResult, *, frame_start: int = 1, field_name: str | None = None,
                         preset: str = "grey_ramp", name: str | None = None):  # fmt: skip
    """A Volume object playing the baked files, step k at frame ``frame_start + k``, with a
    transfer function over the first step's range; the steps' physical times are kept
    on the object (``volviz_times``)."""
    from ..operators.import_grid import object_with_default_tf
    from .vdb_files import read_vdb

    if not result.files:
        raise VolVizError("the bake made no files", element="series")
    first = read_vdb(result.files[0], field_name)[0]
    obj = object_with_default_tf(collection, result.files[0], first, name or result.files[0].name.rsplit("_", 1)[0],
                                 preset=preset, source=result.files[0].parent)  # fmt: skip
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
