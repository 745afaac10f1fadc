"""From named per-particle arrays to Particles: the common column names, and
the ``--columns role=NAME`` mapping for the rest.

Roles: ``x y z`` (or ``position`` for one (N, 3) array), ``mass``, ``h``
(smoothing length), ``density``; every other numeric array becomes a field
(an (N, 3) array, or ``NAME_x NAME_y NAME_z`` / ``vx vy vz`` triplets, a
vector field). Names match case-insensitively.
"""

from __future__ import annotations

import re

import numpy as np

from ..errors import VolVizError
from ..particles import Particles

SYNONYMS = {
    "position": ("position", "positions", "pos", "coordinates", "coords", "xyz", "points"),
    "x": ("x", "pos_x", "position_x"),
    "y": ("y", "pos_y", "position_y"),
    "z": ("z", "pos_z", "position_z"),
    "mass": ("mass", "masses", "m"),
    "h": ("h", "hsml", "smoothing_length", "smoothinglength", "smoothinglengths", "smoothing_lengths"),
    "density": ("density", "densities", "rho", "dens", "rhop"),
}
ROLES = tuple(SYNONYMS)
VELOCITY_TRIPLETS = (("vx", "vy", "vz"), ("velx", "vely", "velz"), ("vel_x", "vel_y", "vel_z"), ("u", "v", "w"))


def parse_columns(text: str | None) -> dict:
    """'x=px,y=py,mass=m' -> {'x': 'px', 'y': 'py', 'mass': 'm'}."""
    if not text:
        return {}
    mapping = {}
    for item in text.split(","):
        role, sep, name = item.partition("=")
        role, name = role.strip().lower(), name.strip()
        if not sep or not name or role not in ROLES:
            raise VolVizError(
                f"bad column mapping {item!r} (expected ROLE=NAME with ROLE one of {', '.join(ROLES)})",
                element="columns",
            )
        mapping[role] = name
    return mapping


_UNITS = re.compile(r"\s*[\[(][^\])]*[\])]\s*")


def canonical(name: str) -> str:
    """A column name as the common-name lookup sees it: lower case, units in brackets
    dropped, dots and spaces as underscores ("Pos.x [m]" -> "pos_x", "Rhop (kg/m^3)" -> "rhop")."""
    return re.sub(r"[.\s]+", "_", _UNITS.sub("", name).strip().lower()).strip("_")


def find_column(arrays: dict, names) -> str | None:
    lookup = {canonical(k): k for k in arrays}
    for name in names:
        if canonical(name) in lookup:
            return lookup[canonical(name)]
    return None


ROLE_NAMES = {"position": "positions", "x": "positions", "y": "positions", "z": "positions", "mass": "masses",
              "h": "smoothing lengths", "density": "densities"}  # fmt: skip


def real_numbers(values, name: str, role: str, path) -> np.ndarray:
    """``values`` (the column ``name`` that plays ``role``) as an array of real numbers, or a
    VolVizError: numpy would turn strings into the numbers they spell and drop complex
    numbers' imaginary parts (and booleans are no masses or positions)."""
    values = np.asarray(values)
    if values.dtype.kind in "iuf":
        return values
    what = {"c": f"complex numbers ({values.dtype})", "U": "text (strings)", "S": "text (strings)"}.get(
        values.dtype.kind, f"values of {values.dtype}"
    )
    raise VolVizError(
        f"column {name!r} holds {what}: the {ROLE_NAMES.get(role, role)} must be real numbers",
        path=path,
        element=name,
    )


def particles_from_arrays(
    arrays: dict,
    *,
    path,
    mapping: dict | None = None,
    units: dict | None = None,
    notes=None,
    length_unit: str = "",
    metres_per_unit: float = 1.0,
):
    """Particles from name -> (N,) or (N, 3) arrays, by the mapping or the common names;
    positions in ``length_unit`` (``Particles.length_unit``, "" where the file states none)."""
    mapping = dict(mapping or {})
    for role, name in mapping.items():
        if name not in arrays:
            raise VolVizError(
                f"column {name!r} for {role} not found (have: {', '.join(arrays)})", path=path, element="columns"
            )
    used = set()

    def take(role):
        name = mapping.get(role) or find_column(arrays, SYNONYMS[role])
        if name is None:
            return None
        used.add(name)
        return real_numbers(arrays[name], name, role, path)

    position = take("position") if "x" not in mapping else None
    if position is not None and position.ndim == 2 and position.shape[1] >= 3:
        positions = position[:, :3]
    else:
        axes = [take(a) for a in "xyz"]
        if any(a is None for a in axes):
            raise VolVizError(
                f"no particle positions: need x, y, z columns or a position array (have: {', '.join(arrays)}; "
                "map others with --columns x=NAME,y=NAME,z=NAME)",
                path=path,
                element="positions",
            )
        positions = np.stack([np.asarray(a, dtype=np.float64).reshape(-1) for a in axes], axis=1)
    masses = take("mass")
    if masses is None:
        masses = np.ones(len(positions))
        if notes is not None:
            notes.append("no mass column: every particle has mass 1")
    h = take("h")
    rho = take("density")
    fields = {}
    rest = {k: np.asarray(v) for k, v in arrays.items() if k not in used}
    for triplet in VELOCITY_TRIPLETS:
        names = [find_column(rest, [t]) for t in triplet]
        if all(names):
            fields["velocity"] = np.stack([rest.pop(n).astype(np.float64).reshape(-1) for n in names], axis=1)
            break
    # Other triplets NAME_x NAME_y NAME_z (also "Name.x [unit]"): one vector field NAME.
    by_canonical = {canonical(k): k for k in rest}
    bases = {c[:-2] for c in by_canonical if c.endswith(("_x", "_y", "_z"))}
    for base in sorted(bases):
        names = [by_canonical.get(f"{base}_{c}") for c in "xyz"]
        if all(names):
            fields[base] = np.stack([rest.pop(n).astype(np.float64).reshape(-1) for n in names], axis=1)
    for name, values in rest.items():
        if values.dtype.kind not in "biuf":
            if notes is not None:
                notes.append(f"array {name!r} of {values.dtype} skipped (not real numbers)")
            continue
        if values.ndim == 1 or (values.ndim == 2 and values.shape[1] in (1, 3)):
            fields[name] = (
                values.reshape(len(values), -1)[:, 0] if values.ndim == 2 and values.shape[1] == 1 else values
            )
        elif notes is not None:
            notes.append(f"array {name!r} of shape {values.shape} skipped (not a scalar or 3-vector)")
    return Particles(
        positions,
        masses,
        h,
        rho,
        fields,
        units or {},
        None if path is None else str(path),
        length_unit,
        metres_per_unit,
    )
