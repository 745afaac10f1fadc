"""CPU reference for the preview's emission-absorption integral.

Slow and obviously correct, written independently of the GLSL ray-marcher:
float64 throughout, rays intersected with the volume box in index space,
each ray's inside segment cut into ``M`` equal pieces (midpoint rule, so the
last piece is never a partial step), trilinear sampling by
``scipy.ndimage.map_coordinates`` with edge clamping, post-classification.

The integral, for colour c(s) and extinction sigma(s) along the ray:
``C = int c sigma exp(-int_0^s sigma) ds`` and ``alpha = 1 - exp(-int sigma)``,
each piece integrated exactly for piecewise-constant c and sigma.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import map_coordinates

from .camera import Camera
from .opacity import opacity_from_optical_depth
from .transfer_function import TransferFunction
from .volume import Volume


def ray_box_interval(origins, directions, lo, hi):
    """Slab test. origins, directions : (N, 3); lo, hi : (3,) box corners.

    Returns (t_enter, t_exit), each (N,), with t_enter clamped to >= 0;
    rays that miss have t_exit <= t_enter. Axis-parallel directions are
    handled without dividing by zero.
    """
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    t_enter = np.zeros(len(o))
    t_exit = np.full(len(o), np.inf)
    for axis in range(3):
        da, oa = d[:, axis], o[:, axis]
        parallel = np.abs(da) < 1e-300
        outside = parallel & ((oa < lo[axis]) | (oa > hi[axis]))
        safe = np.where(parallel, 1.0, da)
        t0 = (lo[axis] - oa) / safe
        t1 = (hi[axis] - oa) / safe
        near = np.where(parallel, -np.inf, np.minimum(t0, t1))
        far = np.where(parallel, np.inf, np.maximum(t0, t1))
        t_enter = np.maximum(t_enter, near)
        t_exit = np.minimum(t_exit, far)
        t_exit = np.where(outside, -np.inf, t_exit)
    return t_enter, t_exit


def _index_rays(volume: Volume, camera: Camera, t_limit=None):
    """Every pixel-centre ray in index space, clipped to the volume box (and to t_limit).

    Returns (origins, unit directions) in index space, world length per unit
    index step, entry and exit distances (index units) and the hit mask.
    t_limit : optional (height, width) world distance from the near plane where rays stop.
    """
    origins, dirs = camera.pixel_centre_rays()
    origins, dirs = origins.reshape(-1, 3), dirs.reshape(-1, 3)
    # The affine's inverse maps world rays to index rays; the world length of
    # a unit index-space step along each ray comes from the linear part.
    world_to_index = np.linalg.inv(volume.index_to_world)
    o_idx = origins @ world_to_index[:3, :3].T + world_to_index[:3, 3]
    d_idx = dirs @ world_to_index[:3, :3].T
    world_per_index = 1.0 / np.linalg.norm(d_idx, axis=1)
    d_idx = d_idx * world_per_index[:, None]
    n = np.asarray(volume.shape, dtype=np.float64)
    t0, t1 = ray_box_interval(o_idx, d_idx, np.full(3, -0.5), n - 0.5)
    if t_limit is not None:
        t1 = np.minimum(t1, np.ravel(t_limit) / world_per_index)
    return o_idx, d_idx, world_per_index, t0, t1, t1 > t0


def _pieces(t0, t1, hit, world_per_index, max_step: float):
    """Rays that hit (indices), their inside lengths (index units) and a piece count
    making every piece at most ``max_step`` world units long."""
    idx = np.flatnonzero(hit)
    length_idx = (t1 - t0)[idx]
    pieces = max(1, int(np.ceil((length_idx * world_per_index[idx]).max(initial=0.0) / max_step)))
    return idx, length_idx, pieces


def sample(volume: Volume, points_idx: np.ndarray) -> np.ndarray:
    """Trilinear samples at (N, 3) index-space points, edges clamped (float64)."""
    return map_coordinates(volume.data.astype(np.float64, copy=False), points_idx.T, order=1, mode="nearest")


def sample_within(volume: Volume, points_idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(values, inside) at (N, 3) index-space points of a field with holes
    (``Volume.has_holes``): trilinear among its inside voxels, sum(w a v) / sum(w a), and
    whether the interpolated mask reaches 1/2 there (edges clamped)."""
    mask = map_coordinates(volume.active.astype(np.float64), points_idx.T, order=1, mode="nearest")
    raw = sample(volume, points_idx)
    values = np.divide(raw, mask, out=np.zeros_like(raw), where=mask > 0)
    return values, mask >= 0.5


def integrate_emission_absorption(
    volume: Volume,
    tf: TransferFunction,
    camera: Camera,
    max_step: float | None = None,
    t_limit=None,
    classification: str = "post",
    lighting=None,
) -> np.ndarray:
    """Reference image (height, width, 4) float64: premultiplied RGB and alpha.

    max_step : longest piece in world units (default: 1/8 of the smallest voxel).
    t_limit : optional (height, width) world distances where opaque geometry stops each ray.
    classification : 'post' interpolates values then applies the TF; 'pre' applies the TF
        to every voxel and interpolates colour and extinction.
    lighting : None, or ``lighting(colors, index_points, world_dirs)`` returning the colours
        lit (``core.lit_reference``: shading, single scattering), each (N, 3).
    """
    if max_step is None:
        max_step = min(volume.voxel_size) / 8.0
    o_idx, d_idx, world_per_index, t0, t1, hit = _index_rays(volume, camera, t_limit)
    world_dirs = camera.pixel_centre_rays()[1].reshape(-1, 3)
    length_idx = np.where(hit, t1 - t0, 0.0)
    length_world = length_idx * world_per_index
    pieces = max(1, int(np.ceil(length_world.max(initial=0.0) / max_step)))

    rgb = np.zeros((len(o_idx), 3))
    log_t = np.zeros(len(o_idx))  # log transmittance so far
    idx = np.flatnonzero(hit)
    if classification == "pre":
        voxel_rgb, voxel_sigma = tf.classify(volume.data)
    piece_idx = length_idx[idx] / pieces
    piece_world = length_world[idx] / pieces
    for m in range(pieces):
        t_mid = t0[idx] + (m + 0.5) * piece_idx
        points = o_idx[idx] + t_mid[:, None] * d_idx[idx]
        if classification == "pre":
            color = np.stack(
                [map_coordinates(voxel_rgb[..., c], points.T, order=1, mode="nearest") for c in range(3)], axis=-1
            )
            sigma = map_coordinates(voxel_sigma, points.T, order=1, mode="nearest")
        else:
            color, sigma = tf.classify(sample(volume, points))
        if lighting is not None:
            color = lighting(color, points, world_dirs[idx])
        tau = sigma * piece_world
        weight = np.exp(log_t[idx]) * opacity_from_optical_depth(tau)
        rgb[idx] += weight[:, None] * color
        log_t[idx] -= tau
    image = np.empty((len(o_idx), 4))
    image[:, :3] = rgb
    image[:, 3] = -np.expm1(log_t)
    return image.reshape(camera.height, camera.width, 4)


def project_values(volume: Volume, camera: Camera, mode: str, max_step: float | None = None) -> np.ndarray:
    """(height, width) maximum ('mip'), minimum ('minip') or length-weighted mean
    ('average') of the field along each ray, NaN where the ray misses the volume."""
    if max_step is None:
        max_step = min(volume.voxel_size) / 8.0
    o_idx, d_idx, world_per_index, t0, t1, hit = _index_rays(volume, camera)
    idx, length_idx, pieces = _pieces(t0, t1, hit, world_per_index, max_step)
    reduce = {"mip": np.maximum, "minip": np.minimum}
    acc = np.full(len(idx), -np.inf if mode == "mip" else np.inf) if mode in reduce else np.zeros(len(idx))
    for m in range(pieces):
        values = sample(volume, o_idx[idx] + (t0[idx] + (m + 0.5) * length_idx / pieces)[:, None] * d_idx[idx])
        acc = reduce[mode](acc, values) if mode in reduce else acc + values / pieces
    out = np.full(len(o_idx), np.nan)
    out[idx] = acc
    return out.reshape(camera.height, camera.width)


def first_hit(
    volume: Volume, camera: Camera, iso: float, max_step: float | None = None, refinements: int = 40
) -> tuple[np.ndarray, np.ndarray]:
    """Where each ray first reaches ``iso``: (world points (height, width, 3), distance
    from the volume entry in world units (height, width)), NaN where it never does.

    Fine steps find the first sample at or above the threshold, then bisection
    on the trilinear field pins the crossing down.
    """
    if max_step is None:
        max_step = min(volume.voxel_size) / 16.0
    o_idx, d_idx, world_per_index, t0, t1, hit = _index_rays(volume, camera)
    idx, length_idx, pieces = _pieces(t0, t1, hit, world_per_index, max_step)
    t_found = np.full(len(idx), np.nan)
    t_prev = t0[idx].copy()
    inside = sample(volume, o_idx[idx] + t_prev[:, None] * d_idx[idx]) >= iso
    t_found[inside] = t_prev[inside]  # the ray starts inside the surface
    done = inside.copy()
    lo, hi = t_prev.copy(), np.full(len(idx), np.nan)
    for m in range(pieces):
        t = t0[idx] + (m + 0.5) * length_idx / pieces
        values = sample(volume, o_idx[idx] + t[:, None] * d_idx[idx])
        crossed = ~done & (values >= iso)
        lo[crossed], hi[crossed] = t_prev[crossed], t[crossed]
        t_prev = np.where(~done & ~crossed, t, t_prev)
        done |= crossed
    bracketed = ~np.isnan(hi)
    hi = np.where(bracketed, hi, lo)
    for _ in range(refinements):
        mid = 0.5 * (lo + hi)
        above = sample(volume, o_idx[idx] + mid[:, None] * d_idx[idx]) >= iso
        hi = np.where(bracketed & above, mid, hi)
        lo = np.where(bracketed & ~above, mid, lo)
    t_found[bracketed] = 0.5 * (lo + hi)[bracketed]
    points_idx = o_idx[idx] + t_found[:, None] * d_idx[idx]
    points = np.full((len(o_idx), 3), np.nan)
    points[idx] = volume.index_to_world_points(points_idx)
    distance = np.full(len(o_idx), np.nan)
    distance[idx] = (t_found - t0[idx]) * world_per_index[idx]
    return points.reshape(camera.height, camera.width, 3), distance.reshape(camera.height, camera.width)


def homogeneous_slab_radiance(color, sigma: float, length: float) -> np.ndarray:
    """Analytic emission-absorption through a homogeneous slab: ``c (1 - exp(-sigma L))``."""
    return np.asarray(color, dtype=np.float64) * opacity_from_optical_depth(sigma * length)


def clip_interval(origins, dirs, enter, leave, planes):
    """(enter, leave) of rays ``origins + t dirs`` (world) cut by world clip planes (nx, ny, nz,
    d), each keeping n.p + d >= 0; a ray parallel to a plane and outside it is left empty."""
    for plane in planes:
        normal, offset = np.asarray(plane[:3], dtype=np.float64), float(plane[3])
        along, dist = dirs @ normal, origins @ normal + offset
        with np.errstate(divide="ignore", invalid="ignore"):
            cut = -dist / along
        enter = np.where(along > 0, np.maximum(enter, cut), enter)
        leave = np.where(along < 0, np.minimum(leave, cut), leave)
        leave = np.where((along == 0) & (dist < 0), -np.inf, leave)
    return enter, leave


def integrate_overlapping(members, camera: Camera, max_step: float) -> np.ndarray:
    """Reference image (height, width, 4) float64 of overlapping volumes as one medium.

    members : (Volume, TransferFunction, object_to_world) each, or with a fourth item, the
    volume's world clip planes (nx, ny, nz, d), keeping n.p + d >= 0: its part of each ray
    ends where they cut it. A volume with holes (``Volume.has_holes``) is sampled within its
    inside mask (``sample_within``), with no medium outside it. Every ray is cut, over the
    world interval where it meets any of the boxes, into equal pieces of at most
    ``max_step`` world units; over each piece every volume adds, for the part of the piece
    inside its box (length l_i), the optical depth sigma_i l_i and the emission
    sigma_i l_i c_i (post-classified trilinear samples at that part's middle, edges
    clamped): the piece's opacity is 1 - exp(-sum sigma_i l_i), its colour the
    depth-weighted mean of the c_i, composited front to back.
    """
    origins, dirs = camera.pixel_centre_rays()
    origins, dirs = origins.reshape(-1, 3), dirs.reshape(-1, 3)
    placed = []
    t0, t1 = np.full(len(origins), np.inf), np.full(len(origins), -np.inf)
    for volume, tf, object_to_world, *clip in members:
        index_to_world = np.asarray(object_to_world, dtype=np.float64) @ volume.index_to_world
        world_to_index = np.linalg.inv(index_to_world)
        o_idx = origins @ world_to_index[:3, :3].T + world_to_index[:3, 3]
        d_idx = dirs @ world_to_index[:3, :3].T  # world distance t along dirs is t along d_idx
        n = np.asarray(volume.shape, dtype=np.float64)
        enter, leave = ray_box_interval(o_idx, d_idx, np.full(3, -0.5), n - 0.5)
        enter, leave = clip_interval(origins, dirs, enter, leave, clip[0] if clip else ())
        hit = leave > enter
        t0 = np.where(hit, np.minimum(t0, enter), t0)
        t1 = np.where(hit, np.maximum(t1, leave), t1)
        placed.append((volume, tf, o_idx, d_idx, enter, np.where(hit, leave, enter)))
    idx = np.flatnonzero(t1 > t0)
    length = (t1 - t0)[idx]
    pieces = max(1, int(np.ceil(length.max(initial=0.0) / max_step)))
    piece = length / pieces
    rgb = np.zeros((len(origins), 3))
    log_t = np.zeros(len(origins))
    for m in range(pieces):
        a, b = t0[idx] + m * piece, t0[idx] + (m + 1) * piece
        tau = np.zeros(len(idx))
        emitted = np.zeros((len(idx), 3))
        for volume, tf, o_idx, d_idx, enter, leave in placed:
            lo, hi = np.maximum(a, enter[idx]), np.minimum(b, leave[idx])
            inside = hi > lo
            if not inside.any():
                continue
            mid = 0.5 * (lo + hi)[inside]
            points = o_idx[idx][inside] + mid[:, None] * d_idx[idx][inside]
            if volume.has_holes:  # no medium where the field is not defined
                values, defined = sample_within(volume, points)
                color, sigma = tf.classify(values)
                sigma = np.where(defined, sigma, 0.0)
            else:
                color, sigma = tf.classify(sample(volume, points))
            depth = sigma * (hi - lo)[inside]
            tau[inside] += depth
            emitted[inside] += depth[:, None] * color
        weight = np.exp(log_t[idx]) * opacity_from_optical_depth(tau)
        color = np.divide(emitted, tau[:, None], out=np.zeros_like(emitted), where=tau[:, None] > 0)
        rgb[idx] += weight[:, None] * color
        log_t[idx] -= tau
    image = np.empty((len(origins), 4))
    image[:, :3] = rgb
    image[:, 3] = -np.expm1(log_t)
    return image.reshape(camera.height, camera.width, 4)
