"""Vector fields on a regular grid (velocity, magnetic field, displacement) and the scalar
fields derived from them for a transfer function: each component, the magnitude, the
divergence and the curl (and its magnitude, the vorticity).

Derivatives are taken in world space: ``np.gradient`` along the index axes (central
differences inside, one-sided at the faces, both second order: exact for a field linear in
space), carried to world axes through the inverse of the affine's linear part, so a rotated
or sheared grid gives the same divergence and curl as an axis-aligned one."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import VolVizError
from .volume import Volume, first_nonfinite_index

# The order of the derivatives' error in the voxel size, inside and at the faces.
DERIVATIVE_ORDER = 2
DERIVED = ("magnitude", "x", "y", "z", "divergence", "curl_magnitude")


@dataclass(frozen=True)
class VectorVolume:
    """A 3-vector per grid vertex.

    data : (nx, ny, nz, 3) float32, indexed [i, j, k, c] (c: the world x, y, z component)
    index_to_world : (4, 4) float64 affine, as a ``Volume``'s
    """

    data: np.ndarray
    index_to_world: np.ndarray
    field_name: str = "velocity"
    units: str = ""

    def __post_init__(self):
        data = np.asarray(self.data)
        if data.ndim != 4 or data.shape[3] != 3 or min(data.shape[:3]) < 1:
            raise VolVizError(f"a vector field is (nx, ny, nz, 3), got shape {data.shape}", element=self.field_name)
        data = np.ascontiguousarray(data, dtype=np.float32)
        bad = first_nonfinite_index(data)
        if bad is not None:
            raise VolVizError(f"value {data[bad]} at voxel {bad[:3]} component {bad[3]} is not finite",
                              element=self.field_name)  # fmt: skip
        affine = np.asarray(self.index_to_world, dtype=np.float64)
        Volume(np.zeros((1, 1, 1), np.float32), affine)  # the affine's own checks
        object.__setattr__(self, "data", data)
        object.__setattr__(self, "index_to_world", affine)

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(int(n) for n in self.data.shape[:3])

    @property
    def voxel_size(self) -> tuple[float, float, float]:
        """World length of one voxel step along i, j and k (as a ``Volume``'s)."""
        return Volume(np.zeros((1, 1, 1), np.float32), self.index_to_world).voxel_size

    def _scalar(self, values, name: str, units: str | None = None) -> Volume:
        return Volume(values.astype(np.float32), self.index_to_world, field_name=name,
                      units=self.units if units is None else units)  # fmt: skip

    def component(self, axis: int | str) -> Volume:
        """The x, y or z component (0, 1, 2) as a scalar Volume."""
        c = "xyz".index(axis) if isinstance(axis, str) else int(axis)
        return self._scalar(self.data[..., c], f"{self.field_name}_{'xyz'[c]}")

    def magnitude(self) -> Volume:
        """|v| per voxel (in float64, stored as float32)."""
        return self._scalar(np.linalg.norm(self.data.astype(np.float64), axis=3), f"{self.field_name}_magnitude")

    def jacobian(self) -> np.ndarray:
        """(nx, ny, nz, 3, 3) float64: J[..., c, b] = d v_c / d x_b in world axes."""
        if min(self.shape) < 3:
            raise VolVizError(
                f"derivatives need 3 voxels along every axis (order {DERIVATIVE_ORDER} at the faces), got {self.shape}",
                element=self.field_name,
            )
        data = self.data.astype(np.float64)
        # index[..., c, a] = d v_c / d i_a
        index = np.stack([np.stack(np.gradient(data[..., c], edge_order=2), axis=-1) for c in range(3)], axis=-2)
        inverse = np.linalg.inv(self.index_to_world[:3, :3])  # d i_a / d x_b
        return index @ inverse

    def divergence(self) -> Volume:
        """div v: the trace of the world Jacobian (per the world unit of length)."""
        jac = self.jacobian()
        units = f"{self.units}/m" if self.units else ""
        return self._scalar(np.trace(jac, axis1=-2, axis2=-1), f"{self.field_name}_divergence", units)

    def curl(self) -> VectorVolume:
        """curl v = (dvz/dy - dvy/dz, dvx/dz - dvz/dx, dvy/dx - dvx/dy)."""
        j = self.jacobian()
        curl = np.stack(
            [j[..., 2, 1] - j[..., 1, 2], j[..., 0, 2] - j[..., 2, 0], j[..., 1, 0] - j[..., 0, 1]], axis=-1
        )
        units = f"{self.units}/m" if self.units else ""
        return VectorVolume(curl.astype(np.float32), self.index_to_world, f"{self.field_name}_curl", units)

    def derived(self, name: str) -> Volume:
        """One of DERIVED as a scalar Volume for the transfer function."""
        if name == "magnitude":
            return self.magnitude()
        if name in ("x", "y", "z"):
            return self.component(name)
        if name == "divergence":
            return self.divergence()
        if name == "curl_magnitude":
            return self.curl().magnitude()
        raise VolVizError(f"unknown derived field {name!r} (known: {', '.join(DERIVED)})", element=self.field_name)


def carried_vector(volume: Volume) -> VectorVolume | None:
    """The vector a volume is the magnitude of (``Volume.vector``: a file's vector array), as a
    ``VectorVolume`` on its grid; None for a scalar field."""
    if volume.vector is None:
        return None
    return VectorVolume(volume.vector, volume.index_to_world, volume.vector_name, volume.units)
