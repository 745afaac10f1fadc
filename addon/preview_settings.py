"""Settings of the GPU ray-march preview, as a typed value."""

from __future__ import annotations

from dataclasses import dataclass

from .errors import VolVizError
from .volume import Volume

PREVIEW_MODES = ("composite",)


@dataclass(frozen=True)
class PreviewSettings:
    """mode : 'composite' (front-to-back emission-absorption)
    samples_per_voxel : ray samples per smallest voxel edge (step = voxel / spv)
    step_world : fixed step in world units; overrides samples_per_voxel when set
    early_termination : stop a ray once its transmittance falls below this (0 disables)
    """

    mode: str = "composite"
    samples_per_voxel: float = 2.0
    step_world: float | None = None
    early_termination: float = 1e-4

    def __post_init__(self):
        if self.mode not in PREVIEW_MODES:
            raise VolVizError(
                f"unknown preview mode {self.mode!r} (known: {', '.join(PREVIEW_MODES)})", element="preview settings"
            )
        if not self.samples_per_voxel > 0:
            raise VolVizError("samples per voxel must be > 0", element="preview settings")
        if self.step_world is not None and not self.step_world > 0:
            raise VolVizError("step length must be > 0", element="preview settings")
        if not 0.0 <= self.early_termination < 1.0:
            raise VolVizError("early termination threshold must be in [0, 1)", element="preview settings")

    def step_length(self, volume: Volume) -> float:
        """World length of one ray-march step for this volume."""
        if self.step_world is not None:
            return float(self.step_world)
        return min(volume.voxel_size) / self.samples_per_voxel

    @property
    def defines(self) -> tuple[tuple[str, str], ...]:
        """The compile-time options of the shader variant these settings need."""
        defines = [("MODE_" + self.mode.upper(), "1")]
        if self.early_termination > 0:
            defines.append(("EARLY_TERMINATION", "1"))
        return tuple(defines)
