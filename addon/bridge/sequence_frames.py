"""Which VDB file a VolViz volume shows at a frame: its file, or for a volume movie the
numbered step Blender picks, and the two steps a slow-motion sequence blends."""

from __future__ import annotations

from pathlib import Path


def _sequence_number(obj, frame: int | None) -> int | None:
    import bpy

    from ...core.time_series import sequence_frame

    data = obj.data
    if frame is None:
        frame = bpy.context.scene.frame_current
    return sequence_frame(frame, data.frame_start, data.frame_duration, data.frame_offset, data.sequence_mode)


def _numbered_file(path: Path, number: int) -> Path:
    stem = path.name[: -len(path.suffix)] if path.suffix else path.name
    digits = len(stem) - len(stem.rstrip("0123456789"))
    if digits == 0:
        return path
    return path.with_name(f"{stem[:-digits]}{number:0{digits}d}{path.suffix}")


def volume_file_at(obj, frame: int | None = None) -> Path | None:
    """The VDB file a VolViz Volume object shows at ``frame`` (default: the scene's):
    its file, or for a sequence the numbered file Blender picks (None outside a
    clipped sequence)."""
    import bpy

    path = Path(bpy.path.abspath(obj.data.filepath))
    if not obj.data.is_sequence:
        return path
    number = _sequence_number(obj, frame)
    return None if number is None else _numbered_file(path, number)


def sequence_stride(obj) -> int:
    """Frames per time step of a sequence baked with ``--stride`` (1 otherwise)."""
    return max(int(obj.get("volviz_stride", 1)), 1)


def steps_shown_at(obj, frame: int | None = None) -> tuple[list[Path], float]:
    """([file], 0) the preview draws at ``frame``; for a slow-motion sequence (baked with a
    stride K, ``volviz_stride``) that interpolates steps, between two baked steps
    ([step before, step after], w): it blends them, (1 - w) before + w after, the values
    the baked in-between file holds. ([], 0) outside a clipped sequence."""
    import bpy

    path = volume_file_at(obj, frame)
    if path is None:
        return [], 0.0
    stride = sequence_stride(obj)
    if not obj.data.is_sequence or stride <= 1 or not obj.volviz.interpolate_steps:
        return [path], 0.0
    number = _sequence_number(obj, frame)
    offset = (number - 1) % stride
    if offset == 0:
        return [path], 0.0
    base = Path(bpy.path.abspath(obj.data.filepath))
    before, after = _numbered_file(base, number - offset), _numbered_file(base, number - offset + stride)
    if not (before.is_file() and after.is_file()):
        return [path], 0.0  # the steps are not all there: the baked frame itself
    return [before, after], offset / stride
