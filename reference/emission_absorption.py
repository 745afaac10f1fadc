"""An emission-absorption reference integrator written with Dr.Jit and registered
with Mitsuba as ``volviz_ea`` (Mitsuba's media have no volumetric emission).

It solves the integral of the preview's composite mode,
``C = int c(s) sigma(s) exp(-int_0^s sigma) ds``, by an independent method:
Mitsuba's sensor makes the rays, Mitsuba's bounding box intersects them with
the volume, Dr.Jit's texture does the trilinear lookups (texel centres at
(i + 1/2) / n, edges clamped), the transfer function is evaluated exactly
from its control points (no LUT), and each ray is cut into equal pieces no
longer than ``step`` world units, in a symbolic loop compiled for the LLVM
backend.

A label map (``LabelTable``) is classified as Cycles reads its mask grids: the 8 voxels
around a point, each ID looked up in the table (Dr.Jit gathers, no texture filtering),
their extinction and emission blended trilinearly.
"""

from __future__ import annotations

import math
import zlib

import numpy as np

from ..core.camera import Camera
from ..core.label_maps import LabelTable
from ..core.transfer_function import LOG_FLOOR, TransferFunction
from ..core.volume import Volume
from .mitsuba_render import mitsuba_module
from .mitsuba_scene import sensor_dict

PLUGIN = "volviz_ea"
# The public name of the integrator (a Mitsuba scene's "type"), and the one this copy of the
# module renders through: a process can import two copies (the installed extension and the
# source tree, each with its own LabelTable class), and each copy's renders must reach its own.
_PLUGIN_ID = f"{PLUGIN}_{zlib.crc32(__name__.encode()):08x}"


def _piecewise_linear(dr, u, points):
    """np.interp of u over ((u_k, value_k), ...) with Dr.Jit operations."""
    first = points[0][1]
    result = first
    for (u0, v0), (u1, v1) in zip(points, points[1:], strict=False):
        span = u1 - u0
        w = dr.clip((u - u0) / span, 0.0, 1.0) if span > 0 else dr.select(u >= u1, 1.0, 0.0)
        segment = v0 + (v1 - v0) * w
        result = dr.select(u >= u0, segment, result)
    return result


def classify(mi, tf: TransferFunction, value):
    """(colour Color3f, sigma Float) of the TF at Dr.Jit values, exactly as the core defines it."""
    import drjit as dr

    x = value
    if tf.log_scale:
        x = dr.log(dr.maximum(x, LOG_FLOOR)) / math.log(10.0)
    offset, scale = tf.normalisation
    u = dr.clip((x - offset) * scale, 0.0, 1.0)
    channels = [_piecewise_linear(dr, u, [(p, c[k]) for p, c in tf.color_points]) for k in range(3)]
    sigma = _piecewise_linear(dr, u, list(tf.extinction_points))
    return mi.Color3f(*channels), mi.Float(sigma)


def classify_labels(mi, ids, lut, shape, p):
    """(colour Color3f, sigma Float) of a label map at texture-space points ``p`` ([0, 1]^3
    along i, j, k; voxel centres at (i + 1/2) / n): the 8 voxels around each, their table
    entries (``ids``: the IDs flat in C order over ``shape``; ``lut``: the (N, 4) table flat)
    weighted trilinearly, edges clamped; emitted colour sum(w sigma c) / sum(w sigma)."""
    import drjit as dr

    x = [p[a] * shape[a] - 0.5 for a in range(3)]
    base = [dr.floor(x[a]) for a in range(3)]
    f = [x[a] - base[a] for a in range(3)]
    rows = len(lut) // 4
    emitted, sigma = [mi.Float(0.0)] * 3, mi.Float(0.0)
    for c in range(8):
        corner = (c & 1, (c >> 1) & 1, c >> 2)
        weight = mi.Float(1.0)
        index = []
        for a in range(3):
            weight *= f[a] if corner[a] else 1.0 - f[a]
            index.append(mi.Int32(dr.clip(base[a] + corner[a], 0, shape[a] - 1)))
        flat = (index[0] * shape[1] + index[1]) * shape[2] + index[2]
        row = mi.Int32(dr.clip(dr.round(dr.gather(mi.Float, ids, flat)), 0, rows - 1)) * 4
        extinction = weight * dr.gather(mi.Float, lut, row + 3)
        emitted = [emitted[k] + extinction * dr.gather(mi.Float, lut, row + k) for k in range(3)]
        sigma += extinction
    inverse = dr.select(sigma > 0.0, 1.0 / sigma, 0.0)
    return mi.Color3f(*(e * inverse for e in emitted)), sigma


_registered: set = set()


def register() -> None:
    """Register ``volviz_ea`` with Mitsuba (once per copy of this module and variant)."""
    mi = mitsuba_module()
    if mi.variant() in _registered:
        return
    _registered.add(mi.variant())
    import drjit as dr

    class EmissionAbsorptionIntegrator(mi.SamplingIntegrator):
        def __init__(self, props):
            super().__init__(props)
            self.step = props.get("step", 1e-3)
            self.volume = None

        def configure(self, volume: Volume, tf: TransferFunction) -> None:
            grid = np.ascontiguousarray(volume.data.transpose(2, 1, 0)[..., None], dtype=np.float32)
            self.texture = mi.Texture3f(mi.TensorXf(grid))
            self.labels = None
            if isinstance(tf, LabelTable):  # IDs and their table, gathered (never filtered)
                ids = mi.Float(np.ascontiguousarray(volume.data, dtype=np.float32).ravel())
                self.labels = (ids, mi.Float(tf.lut().ravel()), tuple(int(n) for n in volume.data.shape))
            box = volume.unit_box_to_world()
            self.world_to_tex = mi.Transform4f(np.linalg.inv(box).tolist())
            self.tex_to_world = mi.Transform4f(box.tolist())
            self.volume, self.tf = volume, tf

        def sample(self, scene, sampler, ray, medium=None, active=True):
            o = self.world_to_tex @ ray.o
            d = self.world_to_tex @ ray.d
            d_len = dr.norm(d)
            d = d / d_len
            hit, t0, t1 = mi.BoundingBox3f(0.0, 1.0).ray_intersect(mi.Ray3f(o, d))
            t0 = dr.maximum(t0, 0.0)
            hit &= active & (t1 > t0)
            world_per_tex = dr.norm(self.tex_to_world @ d)
            length_world = dr.select(hit, (t1 - t0) * world_per_tex, 0.0)
            pieces = mi.UInt32(dr.maximum(dr.ceil(length_world / self.step), 1.0))
            dt = (t1 - t0) / mi.Float(pieces)
            radiance = mi.Color3f(0.0)
            log_t = mi.Float(0.0)
            i = mi.UInt32(0)
            texture, tf, labels = self.texture, self.tf, self.labels

            def cond(i, radiance, log_t):
                return hit & (i < pieces)

            def body(i, radiance, log_t):
                t = t0 + (mi.Float(i) + 0.5) * dt
                q = o + t * d
                if labels is None:
                    color, sigma = classify(mi, tf, texture.eval(q)[0])
                else:
                    color, sigma = classify_labels(mi, *labels, q)
                tau = sigma * dt * world_per_tex
                opacity = dr.select(tau < 1e-4, tau * (1.0 - 0.5 * tau), 1.0 - dr.exp(-tau))
                radiance += dr.exp(log_t) * opacity * color
                return i + 1, radiance, log_t - tau

            i, radiance, log_t = dr.while_loop((i, radiance, log_t), cond, body)
            return radiance, hit, [1.0 - dr.exp(log_t)]  # AOV: alpha

        def aov_names(self):
            return ["alpha"]

    for name in (_PLUGIN_ID, PLUGIN):  # its own name, and the public one (the last copy's)
        mi.register_integrator(name, lambda props: EmissionAbsorptionIntegrator(props))


def render_reference(
    volume: Volume, tf: TransferFunction, camera: Camera, step: float | None = None, pixel_samples: int = 1
) -> np.ndarray:
    """(height, width, 4) float32 premultiplied RGB and alpha: at the pixel centres, or with
    ``pixel_samples`` > 1 the mean of an n x n grid of sub-pixel rays (a box-filtered pixel,
    as Cycles' and Mitsuba's one-pixel box filter integrate it)."""
    mi = mitsuba_module()
    import drjit as dr

    register()
    if step is None:
        step = min(volume.voxel_size) / 32.0
    integrator = mi.load_dict({"type": _PLUGIN_ID, "step": float(step)})
    integrator.configure(volume, tf)
    sensor = mi.load_dict(sensor_dict(camera, spp=1, seed=0))
    scene = mi.load_dict({"type": "scene"})
    # Rays through every pixel's centre, or an n x n grid inside it (row 0 at the top, as the film).
    n = max(1, int(pixel_samples))
    rows, cols = np.mgrid[0 : camera.height, 0 : camera.width]
    image = np.zeros((camera.height * camera.width, 4), dtype=np.float64)
    for sy in range(n):
        for sx in range(n):
            position = mi.Point2f(
                ((cols.ravel() + (sx + 0.5) / n) / camera.width).astype(np.float32),
                ((rows.ravel() + (sy + 0.5) / n) / camera.height).astype(np.float32),
            )
            ray, _ = sensor.sample_ray(0.0, 0.5, position, mi.Point2f(0.5, 0.5))
            radiance, _, (alpha,) = integrator.sample(scene, None, ray)
            dr.eval(radiance, alpha)
            image[:, :3] += np.array(radiance).T  # Color3f converts to (3, N)
            image[:, 3] += np.array(alpha)
    return (image / (n * n)).astype(np.float32).reshape(camera.height, camera.width, 4)
