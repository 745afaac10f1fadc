"""How a series bake converts each step: one typed value that the command line,
the Volume Series dialog, the serial bake and the Dask tasks share, and whose
digest decides which baked steps are still up to date."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

from . import defaults


@dataclass(frozen=True)
class BakeOptions:
    """fields : the fields to convert (None: a grid file's all, a particle file's density,
    a mesh's first); voxel_size and origin : a grid series' placement (metres, over the
    file's, as import-grid's); resolution or voxel_size : the grid of particles and meshes, over
    ``bounds`` ((lo, hi) world corners; None: each step's own box); backend : where
    particles and meshes are resampled; kernel, normalize : the SPH deposit's."""

    fields: tuple[str, ...] | None = None
    resolution: int | None = defaults.RESOLUTION
    voxel_size: float | None = None
    bounds: tuple | None = None
    backend: str = defaults.BACKEND
    origin: tuple | None = None  # a grid series' placement (with voxel_size), as import-grid's
    kernel: str = "cubic"
    normalize: bool = False

    def __post_init__(self):
        # Plain tuples (not lists or arrays), so equal options have one digest.
        if self.fields is not None:
            object.__setattr__(self, "fields", tuple(self.fields) or None)
        if self.bounds is not None:
            lo, hi = self.bounds
            object.__setattr__(self, "bounds", (tuple(map(float, lo)), tuple(map(float, hi))))

    def grid_options(self) -> dict:
        """The grid keywords of ``particle_steps`` and ``mesh_steps`` (a voxel size wins)."""
        return {
            "resolution": None if self.voxel_size else self.resolution,
            "voxel_size": self.voxel_size,
            "bounds": self.bounds,
        }

    def digest(self, kind: str) -> str:
        """SHA-256 of the kind and every option: a baked step is up to date only with the same."""
        settings = json.dumps({"kind": kind, **asdict(self)}, sort_keys=True)
        return hashlib.sha256(settings.encode()).hexdigest()
