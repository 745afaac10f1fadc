"""Mass-conserving deposition of SPH particles onto a grid: the plan that the
GPU pass and the CPU reference share, and the CPU reference itself.

Three deposit regimes, by a particle's smoothing length h in voxels (the smallest side):

* h below ``DepositSettings.box_h``: the kernel integrated over each voxel, as a
  product of three exact 1D cell integrals (``Kernel.cdf``), no normalisation pass;
* otherwise W at the voxel centres (or the mean over ``s^3`` sub-points), normalised
  over the particle's whole footprint so that it deposits exactly its mass;
* h above ``DepositSettings.level_h``: on a grid 2^L times coarser, added to the fine
  one by trilinear prolongation, with a smaller h that makes up for its blur.

The method, its accuracy and the outputs' formulas: docs/user-guide.md, "How a
particle is deposited" (under "SPH particles").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import VolVizError
from .particles import COMPONENTS, DENSITY_FIELD, Particles
from .progress import run_steps
from .sph_grid import ResampleGrid
from .sph_kernels import SUPPORT, kernel

# Elements per vectorised block of the CPU reference (particles x footprint samples).
CPU_BLOCK = 1 << 21
# A particle whose samples hold less than this fraction of its kernel's integral is a
# point mass (all of it in the voxel that contains it): its few samples say little about
# it, and the threshold keeps float32 (GPU) and float64 (CPU) from taking different
# branches for a sample right at the edge of the support. The same value is a define
# of the GPU shader.
POINT_MASS_FRACTION = 1e-3


SMALLEST_WEIGHT = float(np.finfo(np.float32).tiny)
# The largest box_h: a box particle's footprint then spans at most 4 MAX_BOX_H + 2 voxels
# along an axis (the GPU pass keeps one row of factors in a fixed array).
MAX_BOX_H = 4.0
SORT_BRICK = 8  # voxels per side of the bricks a level's particles are sorted by (_sort_key)
MIN_SHRINK = 0.25  # the smallest h' / h of coarse_smoothing_lengths
# A requested field "NAME:vector": the mass-weighted mean of particle vector NAME,
# sum_j m_j v_j W / sum_j m_j W, out as three grids NAME_x, NAME_y, NAME_z.
VECTOR_MARK = ":vector"
MASS_WEIGHT = "__mass"
BOX = 0  # LevelBatch.subsamples of a particle deposited as the separable cell integral
MAX_SUBSAMPLES = 8


@dataclass(frozen=True)
class DepositSettings:
    """kernel : name in sph_kernels.KERNELS
    box_h : smoothing length in voxels below which particles deposit the separable cell
        integral (0: never; at most MAX_BOX_H)
    level_h : smoothing length in voxels above which particles go to coarser levels (inf: never)
    max_level : the coarsest level (2^max_level times the fine voxel)
    subsamples : most sub-points per axis for particles smaller than a voxel (1: point sampling)
    normalize : Shepard-normalise the non-density fields
    min_weight : the Shepard weight below which a voxel is empty
    """

    kernel: str = "cubic"
    box_h: float = 1.0
    level_h: float = 1.5
    max_level: int = 6
    subsamples: int = 2
    normalize: bool = False
    min_weight: float = 0.05

    def __post_init__(self):
        kernel(self.kernel)
        if not (self.level_h > 0):
            raise VolVizError(f"level_h must be > 0, got {self.level_h}", element="level_h")
        if not (0 <= self.box_h <= MAX_BOX_H):
            raise VolVizError(f"box_h must be 0..{MAX_BOX_H}, got {self.box_h}", element="box_h")
        if int(self.subsamples) < 1 or int(self.subsamples) > MAX_SUBSAMPLES:
            raise VolVizError(f"subsamples must be 1..{MAX_SUBSAMPLES}, got {self.subsamples}", element="subsamples")
        if int(self.max_level) < 0:
            raise VolVizError("max_level must be >= 0", element="max_level")
        if not (np.isfinite(self.min_weight) and self.min_weight >= 0):
            raise VolVizError(f"min_weight must be finite and >= 0, got {self.min_weight}", element="min_weight")


# Named settings, best first (the import dialog's Quality and --quality). Their cost and
# error (L1 of the mass distribution against one level, benchmarks/sph_benchmark.py):
# docs/benchmarks.md, "SPH particles".
QUALITY_PRESETS = {
    "accurate": ("Accurate", "Coarse levels only above h = 2 voxels", {"level_h": 2.0}),
    "default": ("Default", "Coarse levels above h = 1.5 voxels", {}),
    "fast": ("Fast", "Coarse levels above h = 1 voxel (voxels much finer than h gain little)", {"level_h": 1.0}),
    "fastest": (
        "Fastest",
        "Coarse levels above h = 0.5 voxel, point samples (L1 11-16 %)",
        {"level_h": 0.5, "box_h": 0.0, "subsamples": 1},
    ),
}


def quality_settings(quality: str, **overrides) -> DepositSettings:
    """DepositSettings of a QUALITY_PRESETS name, with other fields (kernel, normalize...) set."""
    if quality not in QUALITY_PRESETS:
        raise VolVizError(f"unknown quality {quality!r} (known: {', '.join(QUALITY_PRESETS)})", element="quality")
    return DepositSettings(**{**QUALITY_PRESETS[quality][2], **overrides})


@dataclass(frozen=True)
class LevelBatch:
    """The particles deposited on one level, sorted by deposit kind and place (so GPU lanes stay coherent).

    centre : (n, 3) float64 position in the level's voxel indices
    h : (n,) float64 smoothing length deposited with, world units (on a coarse level the
        particle's h shrunk to make up for the prolongation's blur: coarse_smoothing_lengths)
    subsamples : (n,) int sub-points per axis, or BOX (0): the separable cell integral
    explicit : (n,) bool the normalisation is the explicit sum (else analytic; BOX needs none)
    quantities : (n, Q) float64 what each particle carries (m, or (m/rho) A)
    """

    level: int
    grid: ResampleGrid
    centre: np.ndarray
    h: np.ndarray
    subsamples: np.ndarray
    explicit: np.ndarray
    quantities: np.ndarray

    @property
    def count(self) -> int:
        return int(len(self.h))

    @property
    def hvox(self) -> np.ndarray:
        """(n, 3) h in the level's voxels along each axis."""
        return self.h[:, None] / np.asarray(self.grid.spacing)[None, :]

    def part(self, start: int, stop: int) -> LevelBatch:
        """Particles start..stop of the batch (for chunked, cancellable work)."""
        cut = slice(start, stop)
        return LevelBatch(
            self.level,
            self.grid,
            self.centre[cut],
            self.h[cut],
            self.subsamples[cut],
            self.explicit[cut],
            self.quantities[cut],
        )


@dataclass(frozen=True)
class DepositPlan:
    grid: ResampleGrid
    settings: DepositSettings
    quantity_names: tuple[str, ...]
    output_fields: tuple[str, ...]
    levels: tuple[LevelBatch, ...]
    total_mass: float
    outside: int  # particles whose support misses the grid entirely
    # The passes hand back each quantity's sum (named by quantity_names) unfinished: the
    # out-of-core deposit adds a tile's chunks of particles before it finishes them.
    raw: bool = False


@dataclass
class ResampleReport:
    total_mass: float
    mass_on_grid: float
    particles: int
    outside: int
    point_masses: int = 0
    per_level: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return {
            "particles": self.particles,
            "total_mass": self.total_mass,
            "mass_on_grid": self.mass_on_grid,
            "mass_error": (self.mass_on_grid - self.total_mass) / self.total_mass if self.total_mass else 0.0,
            "particles_outside": self.outside,
            "point_mass_particles": self.point_masses,
            "particles_per_level": {str(k): v for k, v in self.per_level.items()},
            "notes": list(self.notes),
        }


def vector_request(name: str) -> str:
    """The field to request for the mass-weighted mean of particle vector ``name``."""
    return f"{name}{VECTOR_MARK}"


def vector_components(name: str) -> tuple[str, str, str]:
    """The output grids of ``vector_request(name)``."""
    return tuple(f"{name}_{c}" for c in COMPONENTS)


def quantity_columns(particles: Particles, fields, normalize: bool) -> tuple[tuple[str, ...], np.ndarray]:
    """The per-particle quantities to deposit for the requested fields: (names, (N, Q)).

    A vector request (``vector_request``) deposits m v_c per component and the mass once
    (``MASS_WEIGHT``): its mean is their ratio, whatever ``normalize`` says."""
    fields = list(dict.fromkeys(fields))
    if not fields:
        raise VolVizError("no fields to resample", element="fields")
    vectors = [f[: -len(VECTOR_MARK)] for f in fields if f.endswith(VECTOR_MARK)]
    fields = [f for f in fields if not f.endswith(VECTOR_MARK)]
    names, columns = [], []
    others = [f for f in fields if f != DENSITY_FIELD]
    if DENSITY_FIELD in fields:
        names.append(DENSITY_FIELD)
        columns.append(particles.masses)
    for name in vectors:
        values = particles.fields[particles.vector_named(name)]
        for component, out in enumerate(vector_components(name)):
            if out in others:
                raise VolVizError(
                    f"{out!r} asked both as a component and as part of the vector {name!r}", element="fields"
                )
            names.append(out + VECTOR_MARK)
            columns.append(particles.masses * values[:, component])
    if vectors:
        names.append(MASS_WEIGHT)
        columns.append(particles.masses)
    if others:
        if particles.densities is None:
            raise VolVizError("fields other than density need particle densities", element="fields")
        volume = np.divide(
            particles.masses, particles.densities, out=np.zeros(particles.count), where=particles.densities > 0
        )
        for name in others:
            names.append(name)
            columns.append(volume * particles.field_values(name))
        if normalize:
            names.append("__weight")
            columns.append(volume)
    return tuple(names), np.stack(columns, axis=1)


def plan_deposit(particles: Particles, grid: ResampleGrid, fields, settings: DepositSettings) -> DepositPlan:
    """Assign every particle a level, its sub-points and its normalisation kind.

    Vectorised over all particles at once (each particle's level sets its voxel size),
    and one sort orders them by level, deposit kind and place (see _sort_key), so each
    level's batch is a slice of one gather. Per-particle values are kept as one
    contiguous array per axis or quantity (a strided (n, 3) gather costs more than three
    column gathers, and the fresh pages of large temporaries are much of the plan's time)."""
    if particles.smoothing_lengths is None:
        raise VolVizError("the particles have no smoothing lengths (estimate them first)", element="smoothing length")
    k = kernel(settings.kernel)
    names, quantities = quantity_columns(particles, fields, settings.normalize)
    h = particles.smoothing_lengths
    spacing = np.asarray(grid.spacing)
    # (3, n): the centre in fine voxel indices, one row per axis.
    centre = np.empty((3, len(h)))
    np.subtract(particles.positions.T, np.asarray(grid.origin)[:, None], out=centre)
    centre /= spacing[:, None]
    touches = touching_grid(centre, h, spacing, grid.shape)
    outside = int(len(h) - np.count_nonzero(touches))
    output = tuple(n.removesuffix(VECTOR_MARK) for n in names if not n.startswith("__"))
    if outside == len(h):  # none reaches the grid (a tile of the out-of-core deposit, say)
        return DepositPlan(grid, settings, names, output, (), float(particles.masses.sum()), outside)
    if math.isinf(settings.level_h):
        level = np.zeros(len(h), dtype=np.int64)
    else:  # floor(log2(h / (level_h voxels))) as frexp's exponent - 1 (0 for h = 0)
        level = np.frexp(h / (spacing.max() * settings.level_h))[1].astype(np.int64)
        level -= 1
        np.clip(level, 0, settings.max_level, out=level)
    levels_used = np.flatnonzero(np.bincount(level[touches] if outside else level))  # sorted, as np.unique
    coarse = len(levels_used) > 1 or levels_used[0] > 0
    ratio = np.ldexp(1.0, level) if coarse else None  # 2^level
    hp, box = deposit_lengths(h, level, ratio, spacing, k, settings.box_h)
    hmin = hp / (spacing.max() if ratio is None else spacing.max() * ratio)
    with np.errstate(divide="ignore"):
        sub = np.ceil(1.0 / np.maximum(hmin, 1e-300))
    sub = np.clip(sub, 1, settings.subsamples).astype(np.int8)
    explicit = hmin < k.lattice_h
    sub[box] = BOX
    explicit &= ~box
    if coarse:  # the centre in its level's voxel indices
        centre += 0.5
        centre /= ratio
        centre -= 0.5
    if outside:
        level[~touches] = settings.max_level + 1  # sorted after every level, then dropped
    order = np.argsort(_sort_key(centre, level, sub, grid.shape), kind="stable")  # a radix sort
    ends = np.cumsum(np.bincount(level)[levels_used])  # the levels come in order: the key's first part
    order = order[: ends[-1]]
    centre = _gather_rows(centre, order).T
    quantities = _gather_rows(quantities.T, order).T
    hp, sub, explicit = (np.take(a, order) for a in (hp, sub, explicit))
    batches = []
    for lv, start, stop in zip(levels_used, [0, *ends[:-1]], ends, strict=True):
        part = slice(int(start), int(stop))
        batch = (centre[part], hp[part], sub[part], explicit[part], quantities[part])
        batches.append(LevelBatch(int(lv), grid.level(int(lv)), *batch))
    return DepositPlan(grid, settings, names, output, tuple(batches), float(particles.masses.sum()), outside)


def touching_grid(centre: np.ndarray, h: np.ndarray, spacing: np.ndarray, shape) -> np.ndarray:
    """(n,) bool: the particles whose support overlaps the grid. All of them when every
    centre lies in it (the usual bounds: a few reductions, not seven passes an axis)."""
    upper = np.asarray(shape) - 0.5
    if np.all(centre.min(axis=1) >= -0.5) and np.all(centre.max(axis=1) < upper):
        return np.ones(len(h), dtype=bool)
    touches = np.ones(len(h), dtype=bool)
    reach = np.empty(len(h))
    for axis, c in enumerate(centre):
        np.multiply(h, SUPPORT / spacing[axis], out=reach)
        reach += 0.5
        touches &= c + reach > -0.5
        touches &= c - reach < upper[axis]
    return touches


def _gather_rows(rows: np.ndarray, order: np.ndarray) -> np.ndarray:
    """(len(rows), len(order)): each row of ``rows`` gathered by ``order``."""
    out = np.empty((len(rows), len(order)), dtype=rows.dtype)
    for row, dst in zip(rows, out, strict=True):
        np.take(row, order, out=dst)
    return out


def _sort_key(centre: np.ndarray, level: np.ndarray, sub: np.ndarray, shape) -> np.ndarray:
    """(n,) uint16: the particle's deposit group (level, then sub-points or BOX), then its
    brick of B^3 voxels of its level (B a power of two, at least SORT_BRICK, as small as
    lets every group's bricks number below 2^16, so numpy sorts the key by radix; the
    particles beyond the last level, level max + 1, come last). Neighbouring GPU lanes
    then run the same code and add into nearby voxels: the caches matter more than the
    compare-and-swap retries of lanes adding to one voxel, which a footprint-major order
    with cells scattered by a hash would spare. A 16-bit key, not cells sorted within the
    bricks by an int64 key, because the finer order gains nothing and its sort costs more
    (the orders compared: docs/benchmarks.md, "How the GPU pass deposits")."""
    fine = np.asarray(shape, dtype=np.int64)
    top = int(level.max())
    shapes = np.maximum(1, -(-fine[None, :] // np.left_shift(1, np.arange(top + 1))[:, None]))  # (level, axis)
    group = level * (MAX_SUBSAMPLES + 1)
    group += sub
    used = np.flatnonzero(np.bincount(group))
    brick = SORT_BRICK
    while True:
        counts = np.prod(-(-shapes[used // (MAX_SUBSAMPLES + 1)] // brick), axis=1)
        if counts.sum() < 1 << 16:
            break
        brick *= 2
    first = np.zeros(group.max() + 1, dtype=np.int32)  # each group's first key
    first[used] = np.cumsum(counts) - counts
    bricks = -(-shapes // brick)  # (level, axis)
    shift = brick.bit_length() - 1
    key = np.take(first, group)

    def per_level(table):  # a level's value for every particle (a number for one level)
        return table[0] if top == 0 else np.take(table.astype(np.int32), level)

    stride = np.int32(1)
    cell = np.empty(len(level), dtype=np.int32)
    for axis in range(3):
        np.rint(centre[axis], out=cell, casting="unsafe")
        np.clip(cell, 0, per_level(shapes[:, axis]) - 1, out=cell)
        cell >>= shift
        cell *= stride
        key += cell
        if axis < 2:
            stride = stride * per_level(bricks[:, axis])
    return key.astype(np.uint16)


def deposit_lengths(h, level, ratio, spacing, k, box_h: float):
    """(h', box) per particle: the smoothing length each deposits with on its level
    (``level`` with ``ratio`` = 2^level, or None when every particle is on the fine
    level), and which of them deposit cell integrals. On the fine level h' = h; on a
    coarse one see coarse_smoothing_lengths."""
    box = (h > 0) & (h < box_h * float(np.min(spacing)))  # as on the fine level
    if ratio is None:
        return h, box
    on_coarse = np.flatnonzero(level > 0)  # (usually the few: computed for them alone)
    hp = h.copy()
    hp[on_coarse], box[on_coarse] = coarse_smoothing_lengths(h[on_coarse], spacing, ratio[on_coarse], k, box_h)
    return hp, box


def coarse_smoothing_lengths(h: np.ndarray, spacing: np.ndarray, ratio, k, box_h: float):
    """(h', box): the smoothing lengths particles deposit with on the level 2^L = ``ratio``
    (a number or one per particle) times coarser than a grid of ``spacing``, and which of
    them deposit cell integrals there.

    Adding a coarse level to the fine grid by trilinear prolongation blurs what it holds
    by a tent one coarse voxel c wide (variance c^2 / 6 along an axis, averaged over where
    particles lie), cell integrals by a further box (c^2 / 12). The kernel is deposited
    with h' such that the spread matches the particle's own:
    h'^2 var_W + blur = h^2 var_W (var_W: Kernel.axis_variance), so the coarse levels
    add no blur to second order (h' at least MIN_SHRINK h), and the smaller footprints cost
    less (the error this removes: docs/user-guide.md, "How a particle is deposited")."""
    ratio = np.asarray(ratio, dtype=np.float64)
    c2 = float(np.mean(np.asarray(spacing, dtype=np.float64) ** 2)) * ratio * ratio  # the coarse voxel's
    tent = c2 / (6.0 * k.axis_variance)
    h2 = h * h
    floor = (MIN_SHRINK * h) ** 2
    point = np.sqrt(np.maximum(h2 - tent, floor))
    box = (h > 0) & (point < box_h * float(np.min(spacing)) * ratio)
    boxed = np.sqrt(np.maximum(h2 - tent - c2 / (12.0 * k.axis_variance), floor))
    return np.where(box, boxed, point), box


# -- CPU reference -------------------------------------------------------------------------------


def _subpoints(s: int) -> np.ndarray:
    """(s^3, 3) sub-point offsets from a voxel centre, in voxels."""
    t = (np.arange(s) + 0.5) / s - 0.5
    return np.stack(np.meshgrid(t, t, t, indexing="ij"), axis=-1).reshape(-1, 3)


def deposit_level_cpu(batch: LevelBatch, kernel_name: str) -> tuple[np.ndarray, int]:
    """(Q, *shape) float64 grids of one level, and the number of point-mass particles.

    Vectorised over blocks of particles with the same footprint, float64.
    """
    k = kernel(kernel_name)
    g = batch.grid
    shape = np.asarray(g.shape)
    nq = batch.quantities.shape[1]
    out = np.zeros((nq, int(np.prod(shape))))
    spacing = np.asarray(g.spacing)
    dv = g.voxel_volume
    extent = np.ceil(SUPPORT * batch.hvox + 1.0).astype(int)
    keys = np.concatenate([extent, batch.subsamples[:, None]], axis=1)
    groups, inverse = np.unique(keys, axis=0, return_inverse=True)
    point_masses = 0
    for gi, key in enumerate(groups):
        members = np.flatnonzero(inverse.ravel() == gi)
        e, s = key[:3], int(key[3])
        axes = [np.arange(-a, a + 1) for a in e]
        offsets = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        if s == BOX:
            _deposit_boxes_cpu(batch, members, e, offsets, k, out)
            continue
        # Only offsets that some member's support can reach: |o| <= 2 h + the distance from
        # the centre voxel to the particle (<= half a voxel per axis) + the sub-points' reach.
        slack = np.linalg.norm((0.5 + (0.5 - 0.5 / s)) * spacing)
        reach = SUPPORT * batch.h[members].max() + slack
        offsets = offsets[np.linalg.norm(offsets * spacing, axis=1) <= reach]
        if not np.any(np.all(offsets == 0, axis=1)):
            offsets = np.vstack([offsets, np.zeros((1, 3), dtype=offsets.dtype)])
        subs = _subpoints(s)
        block = max(1, CPU_BLOCK // (len(offsets) * len(subs)))
        for start in range(0, len(members), block):
            idx = members[start : start + block]
            c = batch.centre[idx]
            h = batch.h[idx]
            base = np.rint(c)
            vox = base[:, None, :] + offsets[None, :, :]
            w = np.zeros(vox.shape[:2])
            live = h > 0
            hs = np.where(live, h, 1.0)[:, None]
            for sp in subs:
                r = np.linalg.norm((vox + sp - c[:, None, :]) * spacing, axis=2)
                w += k(r, hs)
            w *= live[:, None] / len(subs)
            total = w.sum(axis=1) * dv
            explicit = batch.explicit[idx] | ~live
            point = explicit & (total <= POINT_MASS_FRACTION)
            factor = np.where(explicit, 1.0 / np.where(total > 0, total, 1.0), 1.0)
            w *= factor[:, None]
            # A point mass: all of it in the voxel that holds the centre.
            w[point] = 0.0
            centre_offset = int(np.flatnonzero(np.all(offsets == 0, axis=1))[0])
            w[point, centre_offset] = 1.0 / dv
            point_masses += int(point.sum())
            inside = np.all((vox >= 0) & (vox < shape), axis=2)
            flat = np.ravel_multi_index(tuple(np.where(inside[..., None], vox, 0).astype(np.int64).T), shape).T
            flat = flat[inside]
            wi = w[inside]
            rows = np.nonzero(inside)[0]
            for q in range(nq):
                out[q] += np.bincount(flat, wi * batch.quantities[idx[rows], q], minlength=out.shape[1])
    return out.reshape(nq, *shape), point_masses


def box_factors(centre: np.ndarray, h: np.ndarray, spacing: float, k, extent: int):
    """(n, 2 extent + 1) float64: the fraction of each particle's mass in the voxels
    round(centre) - extent .. + extent along one axis (centre in voxel indices, h and
    spacing in world units): the kernel k's 1D marginal integrated over each voxel."""
    edges = np.rint(centre)[:, None] + np.arange(-extent, extent + 2)[None, :] - 0.5
    below = k.cdf((edges - centre[:, None]) * (spacing / h[:, None]))
    return np.maximum(np.diff(below, axis=1), 0.0)


def _deposit_boxes_cpu(batch: LevelBatch, members: np.ndarray, extent, offsets, k, out: np.ndarray) -> None:
    """Add the separable cell integrals of ``members`` (all h > 0) to ``out`` (Q, voxels);
    ``offsets`` are the voxels within ``extent`` of each one's rounded centre, in the
    order of the factors' outer product."""
    g = batch.grid
    shape = np.asarray(g.shape)
    spacing = np.asarray(g.spacing)
    block = max(1, CPU_BLOCK // len(offsets))
    for start in range(0, len(members), block):
        idx = members[start : start + block]
        c, h = batch.centre[idx], batch.h[idx]
        factors = [box_factors(c[:, a], h, spacing[a], k, int(extent[a])) for a in range(3)]
        w = np.einsum("pi,pj,pk->pijk", *factors).reshape(len(idx), -1) / g.voxel_volume
        vox = np.rint(c)[:, None, :] + offsets[None, :, :]
        inside = np.all((vox >= 0) & (vox < shape), axis=2) & (w > 0)
        rows, cols = np.nonzero(inside)
        flat = np.ravel_multi_index(tuple(vox[rows, cols].astype(np.int64).T), shape)
        for q in range(out.shape[0]):
            out[q] += np.bincount(flat, w[rows, cols] * batch.quantities[idx[rows], q], minlength=out.shape[1])


def prolong(coarse: np.ndarray, fine_shape, ratio: int) -> np.ndarray:
    """Trilinear interpolation of a cell-centred grid ``ratio`` times finer (clamped
    at the edges): fine cell i samples coarse coordinate (i + 1/2) / ratio - 1/2.
    Each coarse cell's weights sum to ``ratio`` per axis, so mass is conserved."""
    out = np.asarray(coarse, dtype=np.float64)
    for axis, n_fine in enumerate(fine_shape):
        n_coarse = out.shape[axis]
        if n_coarse == 1:
            out = np.repeat(out, n_fine, axis=axis)
            continue
        x = np.clip((np.arange(n_fine) + 0.5) / ratio - 0.5, 0, n_coarse - 1)
        i0 = np.minimum(np.floor(x).astype(int), n_coarse - 2)
        f = x - i0
        shape = [1] * out.ndim
        shape[axis] = n_fine
        f = f.reshape(shape)
        out = np.take(out, i0, axis=axis) * (1 - f) + np.take(out, i0 + 1, axis=axis) * f
    return out


def combine_levels(plan: DepositPlan, level_grids: dict) -> np.ndarray:
    """(Q, *fine shape) float64: the fine level plus every coarser level prolonged onto it."""
    shape = plan.grid.shape
    total = np.zeros((len(plan.quantity_names), *shape))
    for lv, grids in level_grids.items():
        if lv == 0:
            total += grids
        else:
            for q in range(len(grids)):
                total[q] += prolong(grids[q], shape, 2**lv)
    return total


def _ratio(values: np.ndarray, weight: np.ndarray, floor: float) -> np.ndarray:
    # Weights below float32's smallest normal number are no weight at all (also when
    # the guard is off, min_weight = 0): 0, never 0/0 or a ratio of denormals.
    keep = weight >= max(floor, SMALLEST_WEIGHT)
    return np.divide(values, weight, out=np.zeros_like(values), where=keep)


def mass_floor(settings: DepositSettings, total_mass: float, grid: ResampleGrid) -> float:
    """The mass density a voxel needs for a mass-weighted mean: min_weight of the particles'
    mean over the grid."""
    grid_volume = max(grid.voxel_volume * float(np.prod(grid.shape)), 1e-300)
    return settings.min_weight * total_mass / grid_volume


def finish(plan: DepositPlan, combined: np.ndarray) -> dict:
    """Output grids (name -> (nx, ny, nz) float32) from the combined quantities; a ``raw``
    plan's quantities as they are (name -> float32 sum)."""
    if plan.raw:
        return {name: np.asarray(combined[q], dtype=np.float32) for q, name in enumerate(plan.quantity_names)}
    floor = mass_floor(plan.settings, plan.total_mass, plan.grid)
    return finish_quantities(plan.quantity_names, combined, plan.settings, floor)


def finish_quantities(names, combined, settings: DepositSettings, floor: float) -> dict:
    """``finish`` of quantities ``names`` summed in ``combined`` ((Q, *shape)), the mass
    floor of the vector means given (``mass_floor`` of the whole grid)."""
    grids = {}
    weight = combined[names.index("__weight")] if "__weight" in names else None
    mass = combined[names.index(MASS_WEIGHT)] if MASS_WEIGHT in names else None
    for q, name in enumerate(names):
        if name.startswith("__"):
            continue
        values = combined[q]
        if name.endswith(VECTOR_MARK):
            values = _ratio(values, mass, floor)
            name = name.removesuffix(VECTOR_MARK)
        elif weight is not None and name != DENSITY_FIELD:
            values = _ratio(values, weight, settings.min_weight)
        grids[name] = values.astype(np.float32, copy=False)
    return grids


def resample_steps(plan: DepositPlan, deposit_level, chunk: int):
    """Deposit every level in chunks of ``chunk`` particles, yielding (done, total)
    after each (so the caller can show progress and cancel); returns (grids, report).

    deposit_level : (LevelBatch, kernel name) -> ((Q, *level shape) float64, point masses),
    ``deposit_level_cpu`` or the GPU pass.
    """
    total = sum(b.count for b in plan.levels)
    done, point_masses, level_grids = 0, 0, {}
    for batch in plan.levels:
        acc = None
        for start in range(0, batch.count, chunk):
            grids, points = deposit_level(batch.part(start, min(batch.count, start + chunk)), plan.settings.kernel)
            acc = grids if acc is None else acc + grids
            point_masses += points
            done += min(batch.count, start + chunk) - start
            yield done, total
        level_grids[batch.level] = acc
    combined = combine_levels(plan, level_grids)
    return finish(plan, combined), report_for(plan, combined, point_masses)


def resample_cpu(plan: DepositPlan, chunk: int = 100_000) -> tuple[dict, ResampleReport]:
    """The CPU reference: grids and the report."""
    return run_steps(resample_steps(plan, deposit_level_cpu, chunk))


def report_for(plan: DepositPlan, combined: np.ndarray, point_masses: int) -> ResampleReport:
    count = sum(b.count for b in plan.levels) + plan.outside
    mass = float("nan")
    if DENSITY_FIELD in plan.quantity_names:
        density = combined[plan.quantity_names.index(DENSITY_FIELD)]
        mass = float(density.sum(dtype=np.float64) * plan.grid.voxel_volume)
    report = ResampleReport(
        plan.total_mass, mass, count, plan.outside, point_masses, {b.level: b.count for b in plan.levels}
    )
    if plan.outside:
        report.notes.append(f"{plan.outside} particles lie outside the bounds and were left out")
    return report
