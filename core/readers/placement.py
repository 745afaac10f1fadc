"""Where a grid reader places its voxels in the world: the length units files name (metres
per unit), the user's placement over the file's own (voxel size, origin, scale)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import VolVizError
from ..volume import affine_from_voxel_size

# Metres per length unit, by the names files use for them (NIfTI xyzt_units as nibabel
# spells them, NRRD "space units", DICOM's millimetres, OME-NGFF's UDUNITS names); fmt: skip
# keeps five to a line.
LENGTH_UNITS = {
    "m": 1.0, "meter": 1.0, "metre": 1.0, "meters": 1.0, "metres": 1.0,
    "km": 1e3, "kilometer": 1e3, "dm": 1e-1, "decimeter": 1e-1, "centimeter": 1e-2,
    "cm": 1e-2, "mm": 1e-3, "millimeter": 1e-3, "millimetre": 1e-3, "inch": 0.0254, "foot": 0.3048,
    "um": 1e-6, "µm": 1e-6, "μm": 1e-6, "micron": 1e-6, "microns": 1e-6, "micrometer": 1e-6, "micrometre": 1e-6,
    "nm": 1e-9, "nanometer": 1e-9, "angstrom": 1e-10, "a": 1e-10, "å": 1e-10, "pm": 1e-12, "picometer": 1e-12,
}  # fmt: skip


def length_unit_scale(unit: str, path=None) -> float:
    """Metres per ``unit`` (a name in LENGTH_UNITS; "" or "unknown": 1, the file's numbers as metres)."""
    name = (unit or "").strip().lower()
    if name in ("", "unknown", "none"):
        return 1.0
    if name not in LENGTH_UNITS:
        raise VolVizError(
            f"unknown length unit {unit!r} (known: {', '.join(sorted(set(LENGTH_UNITS)))}; or give a scale)",
            path=path,
            element="units",
        )
    return LENGTH_UNITS[name]


@dataclass(frozen=True)
class Placement:
    """Where the user wants the grid, overriding what the file says.

    voxel_size : float or (3,) world units (metres) per voxel, or None (the file's, else 1)
    origin : (3,) world position of voxel (0, 0, 0), or None (the file's, else 0)
    scale : metres per length unit of the file's placement, or None: from the unit the file
        states (millimetres: 0.001), 1 where it states none. A voxel size and origin given
        here are metres already and are not scaled.
    """

    voxel_size: object = None
    origin: object = None
    scale: float | None = None

    def world_scale(self, unit: str = "", path=None) -> float:
        """The factor from the file's lengths (in ``unit``) to world metres."""
        if self.scale is not None:
            if not (np.isfinite(self.scale) and self.scale > 0):
                raise VolVizError(f"scale must be finite and > 0, got {self.scale}", path=path, element="scale")
            return float(self.scale)
        return length_unit_scale(unit, path)

    def affine(self, file_affine: np.ndarray | None = None, unit: str = "", path=None) -> np.ndarray:
        """The index-to-world affine in metres: the file's (in ``unit``) scaled, then the
        voxel size and origin given here."""
        if file_affine is None:
            file_affine = np.eye(4)
        affine = np.array(file_affine, dtype=np.float64)
        affine[:3, :] *= self.world_scale(unit, path)
        if self.voxel_size is not None:
            size = affine_from_voxel_size(self.voxel_size)
            directions = affine[:3, :3] / np.linalg.norm(affine[:3, :3], axis=0)
            affine[:3, :3] = directions @ size[:3, :3]
        if self.origin is not None:
            affine[:3, 3] = np.asarray(self.origin, dtype=np.float64)
        return affine


# The default: everything from the file.
FROM_FILE = Placement()
