"""The Particles type: an SPH snapshot in world units, validated once.

positions : (N, 3) float64, world units (Blender metres unless the file says otherwise)
masses : (N,) float64, >= 0
smoothing_lengths : (N,) float64, >= 0, or None (estimated by ``sph_estimates``)
densities : (N,) float64, > 0 where the mass is > 0, or None (the SPH sum)
fields : name -> (N,) or (N, 3) float64 per-particle attributes; a vector
    field ``v`` is offered as ``v`` (its magnitude) and ``v_x``, ``v_y``, ``v_z``
units : name -> unit text, where the file has one
length_unit : the length unit of the positions and smoothing lengths, as the file states it
    ("Mpc", "kpc", ...; ``length_unit_of_cm``), "" where it states none; the positions stay
    the file's numbers (one Blender unit is one of it: astrophysical lengths in metres would
    not fit Blender)
metres_per_unit : the metres in one ``length_unit`` (1 where none is stated)

A field can be resampled by name (``field_values``); ``density`` is the mass
density the SPH sum gives on the grid, not the particles' stored value.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import VolVizError

DENSITY_FIELD = "density"
COMPONENTS = ("x", "y", "z")

# Length units snapshots state, in centimetres (a code's U_L, UnitLength_in_cm): the parsec by
# the IAU 2015 definition (648000 / pi AU), the astronomical unit by the IAU 2012 one.
AU_CM = 1.495978707e13
PARSEC_CM = AU_CM * 648000.0 / np.pi
LENGTH_UNITS_CM = {
    "Mpc": 1e6 * PARSEC_CM,
    "kpc": 1e3 * PARSEC_CM,
    "pc": PARSEC_CM,
    "AU": AU_CM,
    "km": 1e5,
    "m": 1e2,
    "cm": 1.0,
}
# How near a stated U_L must be to a unit's to be named by it (files round it: 3.085678e24).
UNIT_MATCH_REL = 1e-3


def length_unit_of_cm(u_l: float) -> str:
    """The name of a length unit given in centimetres: Mpc, kpc, pc, AU, km, m or cm where
    ``u_l`` is within UNIT_MATCH_REL of it, else "N cm"."""
    for name, cm in LENGTH_UNITS_CM.items():
        if abs(u_l / cm - 1.0) <= UNIT_MATCH_REL:
            return name
    return f"{u_l:.6g} cm"


@dataclass(frozen=True)
class Particles:
    positions: np.ndarray
    masses: np.ndarray
    smoothing_lengths: np.ndarray | None = None
    densities: np.ndarray | None = None
    fields: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)
    path: str | None = None
    length_unit: str = ""
    metres_per_unit: float = 1.0

    def __post_init__(self):
        path = self.path
        positions = np.asarray(self.positions, dtype=np.float64)
        if positions.ndim != 2 or positions.shape[1] != 3:
            raise VolVizError(f"positions must be (N, 3), got shape {positions.shape}", path=path, element="positions")
        n = positions.shape[0]
        if n == 0:
            raise VolVizError("the file holds no particles", path=path, element="positions")
        object.__setattr__(self, "positions", positions)
        _check_finite(positions, "positions", path)
        _check_size(np.abs(positions), "position", path)
        masses = _per_particle(self.masses, n, "mass", path)
        if np.any(masses < 0):
            raise VolVizError(f"mass {masses[_first(masses < 0)]} < 0", path=path, element=_at("mass", masses < 0))
        object.__setattr__(self, "masses", masses)
        if self.smoothing_lengths is not None:
            h = _per_particle(self.smoothing_lengths, n, "smoothing length", path)
            if np.any(h < 0):
                raise VolVizError("smoothing length < 0", path=path, element=_at("smoothing length", h < 0))
            _check_size(h, "smoothing length", path)
            object.__setattr__(self, "smoothing_lengths", h)
        if self.densities is not None:
            rho = _per_particle(self.densities, n, "density", path)
            bad = (rho < 0) | ((rho == 0) & (masses > 0))
            if np.any(bad):
                raise VolVizError(
                    f"density {rho[_first(bad)]} (must be > 0 where the mass is > 0)",
                    path=path,
                    element=_at("density", bad),
                )
            object.__setattr__(self, "densities", rho)
        fields = {}
        for name, values in self.fields.items():
            values = np.asarray(values, dtype=np.float64)
            if values.shape not in ((n,), (n, 3)):
                raise VolVizError(
                    f"expected {n} values or {n} 3-vectors, got shape {values.shape}",
                    path=path,
                    element=f"field {name!r}",
                )
            _check_finite(values, f"field {name!r}", path)
            fields[name] = values
        object.__setattr__(self, "fields", fields)

    @property
    def count(self) -> int:
        return int(self.positions.shape[0])

    def field_names(self) -> list[str]:
        """Every resamplable field: density, scalars, vector magnitudes and components."""
        names = [DENSITY_FIELD]
        for name, values in self.fields.items():
            if name == DENSITY_FIELD:
                continue
            names.append(name)
            if values.ndim == 2:
                names += [f"{name}_{c}" for c in COMPONENTS]
        return names

    def vector_named(self, name: str) -> str:
        """The vector field a user's ``name`` means: that key, or the one equal to it ignoring
        case and a plural s (HDF5 snapshots' ``Velocities`` for ``velocity``)."""
        vectors = [n for n, v in self.fields.items() if v.ndim == 2]
        if name in vectors:
            return name

        def key(text: str) -> str:
            text = text.lower()
            return text[:-3] + "y" if text.endswith("ies") else text.removesuffix("s")

        matches = [n for n in vectors if key(n) == key(name)]
        if len(matches) != 1:
            raise VolVizError(
                f"no vector field {name!r} (vectors: {', '.join(vectors) or 'none'})", path=self.path, element="vectors"
            )
        return matches[0]

    def field_values(self, name: str) -> np.ndarray:
        """(N,) float64 values of a scalar field, a vector's magnitude or one component."""
        if name in self.fields:
            values = self.fields[name]
            return values if values.ndim == 1 else np.linalg.norm(values, axis=1)
        base, _, comp = name.rpartition("_")
        if base in self.fields and self.fields[base].ndim == 2 and comp in COMPONENTS:
            return self.fields[base][:, COMPONENTS.index(comp)]
        raise VolVizError(
            f"no field {name!r} (available: {', '.join(self.field_names())})", path=self.path, element="fields"
        )

    def with_estimates(self, smoothing_lengths=None, densities=None) -> Particles:
        """A copy with the smoothing lengths and/or densities replaced."""
        return Particles(
            self.positions,
            self.masses,
            self.smoothing_lengths if smoothing_lengths is None else smoothing_lengths,
            self.densities if densities is None else densities,
            self.fields,
            self.units,
            self.path,
            self.length_unit,
            self.metres_per_unit,
        )


def _first(mask) -> int:
    return int(np.flatnonzero(np.asarray(mask).reshape(len(mask), -1).any(axis=1))[0])


def _at(element: str, mask) -> str:
    return f"{element} of particle {_first(mask)}"


# Beyond this (in metres) a coordinate or a smoothing length is taken as damage, not data: the
# grid over it would have voxels wider than the observable universe (about 1e27 m).
MAX_LENGTH = 1e30


def _check_size(values, element: str, path) -> None:
    too_big = np.asarray(values) > MAX_LENGTH
    if np.any(too_big):
        index = _first(too_big)
        raise VolVizError(
            f"{np.asarray(values)[index].max():.3g} m is beyond {MAX_LENGTH:g} m: not a length a grid can hold "
            f"({int(too_big.reshape(len(too_big), -1).any(axis=1).sum())} particles)",
            path=path,
            element=f"{element} of particle {index}",
        )


def _check_finite(values, element, path) -> None:
    finite = np.isfinite(values)
    if not finite.all():
        bad = ~finite
        index = _first(bad)
        raise VolVizError(
            f"value {np.asarray(values)[index]} is not finite ({int(bad.reshape(len(bad), -1).any(axis=1).sum())} "
            "particles have NaN/Inf)",
            path=path,
            element=f"{element} of particle {index}",
        )


def _per_particle(values, n, element, path) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    if values.ndim == 0:
        values = np.full(n, float(values))
    if values.shape != (n,):
        raise VolVizError(f"expected {n} values, got shape {values.shape}", path=path, element=element)
    _check_finite(values, element, path)
    return values
