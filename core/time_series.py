"""Time series of input files: numbered sequences and ParaView .pvd collections.

A series is a list of steps (index, path, physical time). An XDMF time series
(one file, several steps) gives its steps and times; a 4D grid file (NIfTI, MGH,
PAR/REC, a TIFF hyperstack with a T axis) gives one step per volume along its fourth axis. Numbered files are
found from any one of them, or from a pattern with ``#`` runs or ``*``
(``blob_0001.vdb``, ``snapshot_###.hdf5``, ``out_*.vtu``): the siblings with
the same text around the last run of digits, sorted by that number (not by
name: ``_9`` before ``_10``). A ``.pvd`` gives the files and times it lists.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from .errors import VolVizError

_LAST_DIGITS = re.compile(r"^(.*?)(\d+)(\D*)$")


@dataclass(frozen=True)
class Step:
    index: int  # position in the series, from 0
    path: Path
    time: float  # physical time where the source gives one, else the file number
    number: int | None = None  # the number in the file name
    part: int | None = None  # the time step inside the file (XDMF time series), else None


@dataclass(frozen=True)
class TimeSeries:
    steps: tuple

    def __len__(self) -> int:
        return len(self.steps)

    def __getitem__(self, k) -> Step:
        return self.steps[k]


def _numbered(directory: Path, prefix: str, suffix: str) -> list[Step]:
    pattern = re.compile(re.escape(prefix) + r"(\d+)" + re.escape(suffix) + "$")
    found = []
    for path in directory.iterdir():
        match = pattern.match(path.name)
        if match and path.is_file():
            found.append((int(match.group(1)), path))
    found.sort()
    return [Step(k, path, float(number), number) for k, (number, path) in enumerate(found)]


def find_series(source) -> TimeSeries:
    """The series a file, a pattern or a .pvd names (see the module docstring)."""
    source = Path(source)
    if source.suffix.lower() == ".pvd":
        return _pvd(source)
    if source.is_file():
        from .fe_files import fe_time_steps
        from .readers import grid_time_steps

        times = fe_time_steps(source)
        if times:
            return TimeSeries(tuple(Step(k, source, t, None, k) for k, t in enumerate(times)))
        count = grid_time_steps(source)
        if count > 1:  # a 4D grid file: its steps are the series (time = the step number)
            return TimeSeries(tuple(Step(k, source, float(k), None, k) for k in range(count)))
    name = source.name
    if "#" in name or "*" in name:
        run = re.search(r"#+|\*", name)
        prefix, suffix = name[: run.start()], name[run.end() :]
    else:
        # The number is the last run of digits before the extension (not the 5 of .hdf5).
        ext = ".nii.gz" if name.lower().endswith(".nii.gz") else source.suffix
        match = _LAST_DIGITS.match(name[: len(name) - len(ext)] if ext else name)
        if not match:
            if source.is_file():
                return TimeSeries((Step(0, source, 0.0),))
            raise VolVizError("file not found", path=source)
        prefix, suffix = match.group(1), match.group(3) + ext
    directory = source.parent if str(source.parent) else Path(".")
    if not directory.is_dir():
        raise VolVizError("folder not found", path=directory)
    steps = _numbered(directory, prefix, suffix)
    if not steps:
        raise VolVizError(f"no files {prefix}<number>{suffix}", path=directory)
    return TimeSeries(tuple(steps))


def _pvd(path: Path) -> TimeSeries:
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as err:
        raise VolVizError(f"not a readable .pvd collection ({err})", path=path) from None
    entries = []
    for i, dataset in enumerate(root.iter("DataSet")):
        file = dataset.get("file")
        if not file:
            raise VolVizError("a DataSet without a file", path=path, element=f"DataSet {i}")
        try:
            time = float(dataset.get("timestep", i))
        except ValueError:
            raise VolVizError(
                f"timestep {dataset.get('timestep')!r} is not a number", path=path, element=f"DataSet {i}"
            ) from None
        target = (path.parent / file).resolve()
        if not target.is_file():
            raise VolVizError("file not found", path=target, element=f"DataSet {i} of {path.name}")
        entries.append((time, i, target))
    if not entries:
        raise VolVizError("the collection lists no DataSet", path=path)
    entries.sort()
    return TimeSeries(tuple(Step(k, p, t) for k, (t, _i, p) in enumerate(entries)))


def sequence_frame(frame: int, frame_start: int, frame_duration: int, frame_offset: int = 0, mode: str = "CLIP"):
    """Which file number (1-based, Blender's convention) a Volume sequence shows at ``frame``;
    None where it shows nothing (CLIP outside the range)."""
    if frame_duration < 1:
        return None
    k = frame - frame_start
    if mode == "CLIP" and not 0 <= k < frame_duration:
        return None
    if mode == "EXTEND":
        k = min(max(k, 0), frame_duration - 1)
    elif mode == "REPEAT":
        k %= frame_duration
    elif mode == "PING_PONG":
        period = max(1, 2 * frame_duration - 2)
        k %= period
        if k >= frame_duration:
            k = period - k
    return k + 1 + frame_offset
