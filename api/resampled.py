"""What the library's resample verbs return (light: the verbs check for it without importing
the resampling pipelines)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Resampled:
    """What a resample made: the volumes by field, the pipeline's report (mass on the grid,
    particles outside, notes), the grid and the seconds of each stage, and the vector fields
    kept as vectors (``VectorVolume`` by name). Where a verb takes a volume, it takes this too
    (its first field)."""

    volumes: dict
    report: dict = field(default_factory=dict)
    grid: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    vectors: dict = field(default_factory=dict)

    @property
    def volume(self):
        """The first field's Volume."""
        return next(iter(self.volumes.values()))

    def __getitem__(self, name):
        return self.volumes[name]

    def __repr__(self) -> str:
        fields = ", ".join([*self.volumes, *(f"{name} (vector)" for name in self.vectors)])
        return f"<volviz.Resampled {fields} on {tuple(self.grid.get('shape', ()))}, report {sorted(self.report)}>"
