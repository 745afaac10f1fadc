"""Which physical effects a render simulates, derived from the scene.

An effect that is off costs nothing: the Mitsuba integrator depth, the
Cycles bounce counts and the shader variants all follow this value.
"""

from __future__ import annotations

from dataclasses import dataclass

SCATTERING_LEVELS = ("none", "single", "multiple")


@dataclass(frozen=True)
class Effects:
    """emission : the medium emits light (emission-absorption style)
    scattering : 'none', 'single' or 'multiple' scattering events
    environment : a world background lights the scene
    """

    emission: bool = False
    scattering: str = "none"
    environment: bool = True

    def __post_init__(self):
        if self.scattering not in SCATTERING_LEVELS:
            raise ValueError(f"scattering must be one of {SCATTERING_LEVELS}, got {self.scattering!r}")

    @classmethod
    def for_medium(cls, albedo: float, emission: bool, environment: bool, multiple: bool = False) -> Effects:
        """Scattering only where the albedo is non-zero and there is light to scatter."""
        if albedo <= 0.0 or not environment:
            scattering = "none"
        else:
            scattering = "multiple" if multiple else "single"
        return cls(emission=emission, scattering=scattering, environment=environment)

    def skipped(self) -> tuple[tuple[str, int], ...]:
        """(effect, the Mitsuba max_depth that would simulate it) for each scattering level
        above the one simulated: what the check measures to show what skipping saved."""
        return {
            "none": (("single scattering", 2), ("multiple scattering", -1)),
            "single": (("multiple scattering", -1),),
            "multiple": (),
        }[self.scattering]

    @property
    def mitsuba_max_depth(self) -> int:
        """volpath ``max_depth``: 1 = emitters seen through the medium, 2 = + single scattering."""
        return {"none": 1, "single": 2, "multiple": -1}[self.scattering]

    @property
    def cycles_volume_bounces(self) -> int:
        """Cycles counts bounces after the first scattering event (0 = single scattering)."""
        return {"none": 0, "single": 0, "multiple": 64}[self.scattering]

    def describe(self) -> dict:
        return {"emission": self.emission, "scattering": self.scattering, "environment": self.environment}
