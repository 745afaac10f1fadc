"""Rendering a scene's frames with one engine, as ``volviz render`` and ``Scene.render`` do
(runs in the Blender session): stills and frame ranges to image files or to arrays, a film
(.mp4) encoded from them, or the frames spread over a Dask cluster."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..core.errors import OptionError
from ..core.progress import run_with_progress


@dataclass(frozen=True)
class FrameJob:
    """What to render: ``frames`` with ``engine`` at ``spp``, the legends over them, Cycles'
    frames denoised; on a Dask cluster (``scheduler`` an address, or ``workers`` a local one)
    from a copy of the scene saved beside ``blend`` (the .blend it came from)."""

    engine: str
    spp: int
    frames: tuple
    legend: bool = False
    scale_bar: bool = False
    denoise: bool = False
    scheduler: str | None = None
    workers: int | None = None
    blend: str | None = None

    @property
    def on_cluster(self) -> bool:
        return bool(self.scheduler or self.workers)


def render_scene(scene, engine: str, spp: int, frames, out=None, *, fps: int | None = None, **options):
    """(outputs, seconds per frame rendered) of ``frames`` rendered with ``engine`` at ``spp``
    (``options``: ``FrameJob``'s): ``out`` an image path (``#`` runs become the frame), the
    paths; a film (.mp4), [its path] (at ``fps``, default the scene's); None, the frames as
    arrays ((height, width, 3) linear RGB)."""
    from ..addon.bridge.movie_output import is_movie

    job = FrameJob(engine, int(spp), tuple(frames), **options)
    if out is not None and is_movie(out):
        return _render_movie(scene, job, out, fps)
    return _render_frames_to(scene, job, out)


def _render_frames_to(scene, job: FrameJob, out):
    from ..addon.bridge.render_check import render_frames

    if job.on_cluster:
        if out is None:
            raise OptionError("frames rendered on a cluster go to files: give out", element="--workers")
        return _render_on_farm(scene, job, out)
    frames = list(job.frames)
    steps = render_frames(scene, job.engine, job.spp, frames, out and str(out), job.legend, job.scale_bar, job.denoise)
    return run_with_progress(steps, f"render {job.engine}")


def _render_movie(scene, job: FrameJob, out, fps):
    """The frames rendered to PNGs in a temporary folder, then encoded as the film ``out`` at
    ``fps`` (default the scene's), refused before the first frame when it cannot be written."""
    from ..addon.bridge.movie_output import check_movie_output, encode_movie

    render = scene.render
    width = round(render.resolution_x * render.resolution_percentage / 100)
    height = round(render.resolution_y * render.resolution_percentage / 100)
    fps = fps if fps is not None else render.fps
    check_movie_output(out, width, height, fps)
    with tempfile.TemporaryDirectory(prefix="volviz-film-") as tmp:
        images, timings = _render_frames_to(scene, job, str(Path(tmp) / "####.png"))
        encode_movie(images, out, fps)
    return [str(out)], timings


def _render_on_farm(scene, job: FrameJob, out):
    """The frames rendered on a Dask cluster, one task a frame, from a copy of the scene as it
    is set up now (saved beside the scene's .blend, so its relative paths hold, and removed)."""
    from ..addon.bridge.dask_bake import open_client
    from ..addon.bridge.render_check import frame_targets
    from ..addon.bridge.render_farm import farm_frames
    from ..addon.bridge.scene_files import save_as

    if job.blend is None:
        raise OptionError("a cluster renders a saved scene: save it first", element="--workers")
    source = Path(job.blend).resolve()
    copy = source.with_name(f".{source.stem}.volviz-farm.blend")
    save_as(copy, copy=True)
    render = scene.render
    options = {
        "resolution": (render.resolution_x, render.resolution_y),
        "percentage": render.resolution_percentage,
        "denoise": job.denoise,
        "legend": job.legend,
        "scale": job.scale_bar,
        "skip_existing": not render.use_overwrite,
    }
    frames = list(job.frames)
    targets = frame_targets(str(out), frames)
    for path in targets.values():
        path.parent.mkdir(parents=True, exist_ok=True)
    client, cluster = open_client(job.scheduler, job.workers)
    try:
        steps = farm_frames(client, copy, job.engine, job.spp, frames, targets, options)
        paths, seconds = run_with_progress(steps, f"render {job.engine} on Dask")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
        copy.unlink(missing_ok=True)
    return list(paths.values()), [seconds[f] for f in sorted(seconds)]
