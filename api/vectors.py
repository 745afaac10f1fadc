"""The library's vector-field verbs: a file's or a resample's vector, streamlines through it
(the CPU reference without Blender, the GPU pass in the session), and probes of a field at
points and along a line (``volviz probe``'s).

    flow = volviz.vectors("flow.vti")                    # a VectorVolume, bpy-free
    lines = volviz.streamlines(flow, seeds, max_length=2.0)
    values = volviz.probe(volume, [[0.1, 0.2, 0.3]])
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core import defaults
from ..core.errors import OptionError
from ..core.probing import Profile, line_profile, probe
from ..core.streamlines import Streamline, StreamlineSettings, joined_both_ways, reversed_field
from ..core.vdb_placement import is_vdb
from ..core.vector_fields import VectorVolume, carried_vector
from ..core.volume import Volume
from . import session
from .resampled import Resampled

__all__ = ["vectors", "streamlines", "probe", "profile"]


def vectors(source, field: str | None = None) -> VectorVolume:
    """The vector field of ``source``: a file (a VDB's vector grid through the session; any
    other reader's vector array, bpy-free), a ``Volume`` that carries one (the magnitude a
    reader made), or a ``Resampled`` (``.vectors``); ``field`` names it where there are several."""
    if isinstance(source, VectorVolume):
        return source
    if isinstance(source, Resampled):
        return _only(source.vectors, field, "the resample")
    if isinstance(source, Volume):
        found = carried_vector(source)
        if found is None:
            raise OptionError(f"{source.field_name!r} is a scalar field, not a vector's magnitude", element="vectors")
        return found
    path = Path(source)
    if is_vdb(path):
        return session.call("addon.bridge.streamline_curves", "vector_grid_of", str(path), field)
    from .verbs import read_all

    found = {v.vector_name: carried_vector(v) for v in read_all(path) if v.vector is not None}
    return _only(found, field, str(path))


def _only(found: dict, field, what: str) -> VectorVolume:
    if field is not None:
        if field not in found:
            raise OptionError(f"{what} has no vector {field!r} (has: {', '.join(found) or 'none'})", element="field")
        return found[field]
    if len(found) != 1:
        names = ", ".join(found) or "none"
        raise OptionError(f"{what} holds {len(found)} vector fields ({names}): give field=", element="field")
    return next(iter(found.values()))


def streamlines(
    field,
    seeds,
    *,
    tolerance: float = 1e-5,
    step: float | None = None,
    max_length: float | None = None,
    max_steps: int = 2000,
    fixed: bool = False,
    both: bool = False,
    backend: str = "cpu",
) -> list[Streamline]:
    """Streamlines from world ``seeds`` (N, 3) through ``field`` (anything ``vectors`` takes),
    as ``volviz streamlines`` traces them: RK4, adaptive (``tolerance``, world units a step)
    or ``fixed`` at ``step`` (default a voxel), ending at the box, at rest, at ``max_length``
    or after ``max_steps``; ``both``: the upstream half joined before each. ``backend`` cpu
    (float64, no Blender) or gpu (the compute pass in the session; float32). Each line's
    ``points``, ``speed``, ``arc`` and ``end``."""
    field = vectors(field)
    if backend not in defaults.BACKENDS:
        raise OptionError(f"backend must be one of {defaults.BACKENDS}, got {backend!r}", element="backend")
    settings = StreamlineSettings.on_grid(
        field, tolerance=tolerance, step=step, max_length=max_length, max_steps=max_steps, fixed=fixed
    )
    seeds = np.atleast_2d(np.asarray(seeds, dtype=np.float64))
    if backend == "gpu":
        return session.call("api.vectors", "traced", field, seeds, settings, both, "gpu")
    return traced(field, seeds, settings, both, "cpu")


def traced(field, seeds, settings, both: bool, backend: str) -> list:
    """The lines on ``backend`` (in the session for the GPU pass)."""
    from ..core.progress import run_steps

    if backend == "gpu":
        from ..addon.bridge.resample_passes import streamline_pass

        trace_steps = streamline_pass("gpu")
    else:
        from ..core.streamlines import trace_steps
    lines = run_steps(trace_steps(field, seeds, settings))
    if both:
        lines = joined_both_ways(lines, run_steps(trace_steps(reversed_field(field), seeds, settings)))
    return lines


def profile(volume: Volume, start, end, samples: int = 200) -> Profile:
    """The field along the segment from ``start`` to ``end`` (world points), ``samples``
    probes both ends included, as ``volviz probe --line`` samples it (``.csv()`` its table)."""
    return line_profile(volume, start, end, samples)


probe = probe  # re-exported: (N,) values at world points, NaN outside the grid
