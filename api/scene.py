"""``volviz.Scene``: volumes, a camera, lights and a look in the session's Blender scene;
saved as a .blend that F12 renders as set up, rendered in Cycles, EEVEE, Mitsuba or the
VolViz engine, checked against Mitsuba. One Scene at a time per session (the session holds
one Blender file): a new or opened Scene replaces the last, which then refuses to work."""

from __future__ import annotations

import itertools
import tempfile
from pathlib import Path

from ..core import defaults
from ..core.errors import OptionError
from ..core.volume import Volume
from . import session
from .image import Image
from .resampled import Resampled

OPS = "api.scene_ops"


class Scene:
    """A render-ready scene: ``Scene(volume, ...)`` (each volume added with ``tf``, ``preset``
    and ``style``, as ``add`` takes them) or ``Scene()`` then ``add``.

    Volumes added from memory are written as VDB files into ``folder`` (default a temporary
    work folder; ``save`` copies them beside the .blend). The camera frames the volumes as
    they are added until it is placed (``frame``, ``camera = ...``, ``orbit``)."""

    def __init__(
        self,
        *volumes,
        resolution=(960, 540),
        look: str | None = None,
        folder=None,
        tf=None,
        preset: str = defaults.PRESET,
        style: str = defaults.STYLE,
    ):
        self._folder = Path(folder) if folder is not None else None
        self._work = None
        self._generation = session.call(OPS, "new_scene")
        self.resolution = resolution
        for volume in volumes:
            self.add(volume, tf=tf, preset=preset, style=style)
        if look is not None:
            self.look(look)

    @classmethod
    def open(cls, blend) -> Scene:
        """A saved .blend file as the scene (its camera, lights and volumes as saved)."""
        scene = cls.__new__(cls)
        scene._folder, scene._work = None, None
        scene._generation = session.call(OPS, "open_scene", str(blend))
        return scene

    def _call(self, function, *args, **kwargs):
        return session.call(OPS, function, self._generation, *args, **kwargs)

    def _vdb_path(self, name: str) -> Path:
        if self._folder is None and self._work is None:
            self._work = Path(tempfile.mkdtemp(prefix="volviz-scene-"))
        folder = self._folder or self._work
        path = folder / f"{name}.vdb"
        for k in itertools.count(2):  # a second volume of the same name: name_2.vdb, ...
            if not path.exists():
                return path
            path = folder / f"{name}_{k}.vdb"

    def add(self, volume, *, tf=None, preset: str = defaults.PRESET, style: str = defaults.STYLE, name=None, **options):
        """Add a volume: a ``Volume`` (or a list of them, one VDB), a resample's result (every
        field), or a file (imported as ``volviz import-grid`` does, the reader ``options`` by
        its names: ``format``, ``field``, ``voxel_size``, ...; ``labels=True`` for a label
        map). ``tf``: one TransferFunction for every field (default ``preset`` over each
        field's range); ``style``: emission or scattering. The objects' names."""
        from .reading import reader_options

        if isinstance(volume, (str, Path)):
            labels = options.pop("labels", None)
            stem = name or Path(volume).name.split(".")[0]
            vdb = None if Path(volume).suffix.lower() == ".vdb" else self._vdb_path(stem)
            return self._call(
                "add_file",
                str(volume),
                vdb and str(vdb),
                tf=tf,
                preset=preset,
                style=style,
                labels=labels,
                **reader_options(**options),
            )
        if options:
            raise OptionError(
                f"reader options ({', '.join(options)}) go with a file, not a volume", element="Scene.add"
            )
        if isinstance(volume, Resampled):
            volumes = list(volume.volumes.values())
        elif isinstance(volume, Volume):
            volumes = [volume]
        else:
            volumes = list(volume)
        if not volumes or not all(isinstance(v, Volume) for v in volumes):
            raise OptionError(
                "Scene.add takes a Volume, a list of them, a resample's result or a file", element="Scene.add"
            )
        vdb = self._vdb_path(name or volumes[0].field_name)
        return self._call("add_volumes", volumes, str(vdb), tf=tf, preset=preset, style=style)

    @property
    def resolution(self) -> tuple[int, int]:
        return tuple(self._call("describe")["resolution"])

    @resolution.setter
    def resolution(self, size) -> None:
        width, height = (int(v) for v in size)
        if width < 1 or height < 1:
            raise OptionError(f"a resolution is two sizes >= 1, got {size}", element="Scene.resolution")
        self._call("set_resolution", width, height)

    @property
    def camera(self):
        """The scene camera as a ``Camera`` (view, projection, size); set one to place it."""
        return self._call("camera_of")

    @camera.setter
    def camera(self, camera) -> None:
        self._call("set_camera", camera)

    def frame(self, direction=None, fov: float | None = None) -> Scene:
        """Aim the camera so that every volume fills the view, from ``direction`` (from the
        volumes' centre towards the camera; default the camera's own), ``fov`` degrees wide."""
        self._call("frame", None if direction is None else tuple(float(v) for v in direction), fov)
        return self

    def orbit(self, degrees: float = 360.0, frames=(1, 120)) -> Scene:
        """A turntable of the camera about the vertical through the volumes' centre over
        ``frames`` (first, last), the scene's frame range set to them."""
        first, last = (int(f) for f in frames)
        self._call("orbit", float(degrees), first, last)
        return self

    def add_light(self, kind: str = "sun", *, direction=None, position=None, power=None, color=(1.0, 1.0, 1.0)) -> str:
        """A sun (``direction`` it shines along, ``power`` W/m^2) or a point light
        (``position``, ``power`` W); its object's name."""
        return self._call("add_light", kind, direction=direction, position=position, power=power, color=color)

    def look(self, name: str) -> Scene:
        """The world and key light of a look (dark, studio, ... as ``--look``)."""
        self._call("set_look", name)
        return self

    def save(self, blend, *, engine: str | None = None, preset: str | None = None) -> Path:
        """Save as ``blend``, F12 set up for ``engine`` (cycles, eevee, preview; default
        cycles) and a render preset; volumes made in memory are copied into
        ``BLEND_volumes/`` beside it, every path relative: the folder moves as one."""
        work = None if self._work is None else (str(self._work),)
        return Path(self._call("save", str(blend), engine, preset, work))

    def render(
        self,
        engine: str = "cycles",
        *,
        spp: int | None = None,
        frames=None,
        out=None,
        legend: bool = False,
        scale_bar: bool = False,
        denoise: bool = False,
        fps: int | None = None,
        workers: int | None = None,
        scheduler: str | None = None,
    ):
        """Render the current frame (or ``frames``, a list or range) with ``engine`` (cycles,
        eevee, mitsuba, preview) at ``spp`` samples per pixel (default 64), as ``volviz
        render`` does. Without ``out``: an ``Image`` (a list for several frames); with it, the
        frames written there (``#`` runs become the frame number) or a film (``.mp4`` at
        ``fps``, default the scene's), and their paths. ``workers`` (a local Dask cluster of
        that many processes) or ``scheduler``: the frames rendered there (a saved scene)."""
        images, seconds = self._call(
            "render",
            engine,
            spp,
            None if frames is None else list(frames),
            None if out is None else str(out),
            legend=legend,
            scale_bar=scale_bar,
            denoise=denoise,
            fps=fps,
            workers=workers,
            scheduler=scheduler,
        )
        if out is not None:
            return [Path(p) for p in images]
        made = [
            Image(image, {"engine": engine, "spp": spp, "seconds": t}) for image, t in zip(images, seconds, strict=True)
        ]
        return made[0] if frames is None else made

    def check(
        self,
        engine: str = "mitsuba",
        *,
        spp: int = defaults.CHECK_SPP,
        runs: int = defaults.CHECK_RUNS,
        out="out/check",
        **options,
    ) -> dict:
        """``volviz check``: Cycles against Mitsuba within Monte Carlo noise (``engine``
        mitsuba), or the lit preview against Cycles (``preview``); the report, its
        ``verdict`` PASS, FAIL or INCONCLUSIVE (``detect``, ``max_runs``, ``keep_runs`` as the
        command line's)."""
        return self._call("check", engine, spp, runs, str(out), **options)

    def _repr_png_(self) -> bytes | None:
        try:
            return self.render("preview")._repr_png_()
        except Exception:  # a scene with nothing to show: the text view
            return None

    def __repr__(self) -> str:
        about = self._call("describe")
        width, height = about["resolution"]
        return (
            f"<volviz.Scene {len(about['volumes'])} volume(s) {about['volumes']}, {width}x{height}, {about['engine']}>"
        )
