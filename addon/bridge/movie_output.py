"""Films: rendered frames encoded as an H.264 MP4 by Blender's own FFmpeg (the frames as an
image strip of a scene of their own, rendered as an animation through the sequencer, with
the Standard view so their sRGB colours pass unchanged)."""

from __future__ import annotations

import os
from pathlib import Path

from ...core.errors import VolVizError
from ...core.terminal import captured_output

MOVIE_SUFFIXES = (".mp4",)
MOVIE_SCENE = "VolViz Film"


def is_movie(path) -> bool:
    return Path(path).suffix.lower() in MOVIE_SUFFIXES


def check_movie_output(path, width: int, height: int, fps: int) -> None:
    """Refuse, before any frame is rendered, a film that could not be written: a folder that
    cannot be made or written to, a size H.264 cannot hold (its 4:2:0 colour needs an even
    width and height), a frame rate that is not a positive whole number."""
    path = Path(path)
    if width % 2 or height % 2:
        raise VolVizError(
            f"an H.264 film needs an even width and height, the frames are {width} x {height} (give --resolution)",
            path=path,
            element="size",
        )
    if fps < 1:
        raise VolVizError(f"a film's frame rate is a whole number >= 1, got {fps}", path=path, element="--fps")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        probe = path.with_name(f".{path.name}.{os.getpid()}.probe")
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as err:
        raise VolVizError(f"cannot be written ({err.strerror or err})", path=path) from None
    if path.is_dir():
        raise VolVizError("is a folder, not a film's file", path=path)


def encode_movie(frame_paths, path, fps: int) -> Path:
    """The PNG frames ``frame_paths`` (one folder, all one size) as an H.264 MP4 at ``fps``."""
    import bpy

    frame_paths = [Path(p) for p in frame_paths]
    if not frame_paths:
        raise VolVizError("a film needs at least one frame", path=path)
    first = bpy.data.images.load(str(frame_paths[0]), check_existing=False)
    width, height = first.size
    bpy.data.images.remove(first)
    scene = bpy.data.scenes.new(MOVIE_SCENE)
    try:
        editor = scene.sequence_editor_create()
        strip = editor.strips.new_image("frames", str(frame_paths[0]), 1, 1)
        for frame in frame_paths[1:]:
            strip.elements.append(frame.name)
        scene.frame_start, scene.frame_end = 1, len(frame_paths)
        render = scene.render
        render.resolution_x, render.resolution_y, render.resolution_percentage = width, height, 100
        render.fps, render.fps_base = int(fps), 1.0
        render.use_sequencer = True
        scene.view_settings.view_transform = "Standard"
        scene.view_settings.look = "None"
        image = render.image_settings
        image.media_type = "VIDEO"
        image.file_format = "FFMPEG"
        render.ffmpeg.format = "MPEG4"
        render.ffmpeg.codec = "H264"
        render.ffmpeg.constant_rate_factor = "HIGH"
        render.filepath = str(Path(path).resolve())
        with captured_output():  # FFmpeg's "Video append frame" lines
            bpy.ops.render.render(animation=True, scene=scene.name)
    finally:
        bpy.data.scenes.remove(scene)
    if not Path(path).is_file():
        raise VolVizError("Blender's FFmpeg wrote no film (see the messages above)", path=path)
    return Path(path)


def movie_frames(path) -> tuple[int, tuple[int, int]]:
    """(frames, (width, height)) of a film, as Blender reads it back."""
    import bpy

    clip = bpy.data.movieclips.load(str(Path(path).resolve()))
    try:
        return int(clip.frame_duration), (int(clip.size[0]), int(clip.size[1]))
    finally:
        bpy.data.movieclips.remove(clip)
