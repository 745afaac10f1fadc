"""Settings of the GPU ray-march preview, as a typed value.

Every mode and effect is a compile-time option of the shader (``defines``):
an effect that is off is not in the compiled code at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import VolVizError
from .lighting import Lights, Shading
from .volume import Volume

# composite: front-to-back emission-absorption; mip / minip: maximum / minimum
# intensity projection; average: mean value along the ray (X-ray); iso: first
# hit above a threshold, shaded; dvt: distance to that first hit.
PREVIEW_MODES = ("composite", "mip", "minip", "average", "iso", "dvt")
FIRST_HIT_MODES = ("iso", "dvt")
MAX_CLIP_PLANES = 12  # a clip box's six and six plane objects (or --clip-plane)
MAX_ISOSURFACES = 4  # surfaces of one volume drawn together in iso mode


@dataclass(frozen=True)
class PreviewSettings:
    """mode : one of PREVIEW_MODES
    samples_per_voxel : ray samples per smallest voxel edge (step = voxel / spv)
    step_world : fixed step in world units; overrides samples_per_voxel when set
    early_termination : stop a composite ray once its transmittance falls below this (0 disables)
    iso_value : the threshold of 'iso' and 'dvt' (field units)
    shading : Phong shading of the isosurface (gradients by central differences)
    jitter : randomise each ray's first step (against wood-grain artefacts)
    empty_skip : skip bricks of 8^3 voxels that cannot contribute: transparent under the TF
        (composite) or entirely below the threshold (iso, dvt); same image, faster
    projection_bound : MIP and MinIP (with empty_skip) first walk the brick ranges for a value
        the ray reaches for sure and pass over every brick beyond it; same image, faster
    clip_planes : up to MAX_CLIP_PLANES world-space planes (nx, ny, nz, d); the half-space n.p + d >= 0 is kept
    output_normals : 'iso' writes the world-space surface normal instead of a colour (for tests)
    pre_classification : composite classifies each voxel first and interpolates colour and
        extinction (an RGBA texture, 4x the memory) instead of interpolating the value
    pre_integration : composite looks each full step up in a pre-integrated table
        (front and back value), so thin TF features survive large steps
    opacity_correction : False uses each sample's opacity for one voxel whatever the
        step (the naive scheme, kept only to measure what correction buys)
    additive : the image (premultiplied) is added to what is drawn before it instead of
        composited over it: the channels of a microscopy file, each with its own TF, as
        microscopy viewers combine them (a MIP per channel, summed); overlapping channels
        in the plain composite are drawn as one medium instead (their light adds, each
        dims what lies behind it), as Cycles, EEVEE and the reference render them
    shaded : composite with gradient Blinn-Phong lighting (a ``core.lighting.Shading``), or None
    isosurfaces : 'iso' with several surfaces, each (value, (r, g, b), opacity), up to
        MAX_ISOSURFACES: every crossing of each along the ray (in and out) refined, shaded and
        composited front to back by its opacity; replaces iso_value (empty: the one surface of
        iso_value, opaque, in the TF's colour)
    lit : composite as single scattering of lights with volumetric shadows (a
        ``core.lighting.Lights``; the TF colour is the albedo), or None. Shaded and lit are
        composite-only and exclusive; a label map takes neither
    """

    mode: str = "composite"
    samples_per_voxel: float = 2.0
    step_world: float | None = None
    early_termination: float = 1e-4
    iso_value: float = 0.5
    shading: bool = True
    jitter: bool = False
    empty_skip: bool = True
    projection_bound: bool = True
    clip_planes: tuple = ()
    output_normals: bool = False
    pre_classification: bool = False
    pre_integration: bool = False
    opacity_correction: bool = True
    additive: bool = False
    shaded: Shading | None = None
    lit: Lights | None = None
    isosurfaces: tuple = ()

    def __post_init__(self):
        if self.mode not in PREVIEW_MODES:
            raise VolVizError(
                f"unknown preview mode {self.mode!r} (known: {', '.join(PREVIEW_MODES)})", element="preview settings"
            )
        if not self.samples_per_voxel > 0:
            raise VolVizError("samples per voxel must be > 0", element="preview settings")
        if self.step_world is not None and not self.step_world > 0:
            raise VolVizError("step length must be > 0", element="preview settings")
        if not 0.0 <= self.early_termination < 1.0:
            raise VolVizError("early termination threshold must be in [0, 1)", element="preview settings")
        if not np.isfinite(self.iso_value):
            raise VolVizError("iso value must be finite", element="preview settings")
        planes = tuple(tuple(float(c) for c in plane) for plane in self.clip_planes)
        if len(planes) > MAX_CLIP_PLANES or any(len(p) != 4 or np.linalg.norm(p[:3]) == 0 for p in planes):
            raise VolVizError(
                f"up to {MAX_CLIP_PLANES} clip planes (nx, ny, nz, d) with a non-zero normal",
                element="preview settings",
            )
        object.__setattr__(self, "clip_planes", planes)
        surfaces = tuple((float(v), tuple(float(c) for c in rgb), float(a)) for v, rgb, a in self.isosurfaces)
        if len(surfaces) > MAX_ISOSURFACES or any(
            not np.isfinite(v) or len(rgb) != 3 or not 0.0 <= a <= 1.0 for v, rgb, a in surfaces
        ):
            raise VolVizError(
                f"up to {MAX_ISOSURFACES} isosurfaces, each a finite value, an RGB colour and an opacity in [0, 1]",
                element="preview settings",
            )
        object.__setattr__(self, "isosurfaces", surfaces)
        if self.shaded is not None and self.lit is not None:
            raise VolVizError("shaded and lit are two lightings: choose one", element="preview settings")
        if self.mode != "composite" and (self.shaded is not None or self.lit is not None):
            raise VolVizError(
                f"shading and the lit preview light the composite mode, not {self.mode!r}", element="preview settings"
            )

    def step_length(self, volume: Volume) -> float:
        """World length of one ray-march step for this volume."""
        if self.step_world is not None:
            return float(self.step_world)
        return min(volume.voxel_size) / self.samples_per_voxel

    @property
    def defines(self) -> tuple[tuple[str, str], ...]:
        """The compile-time options of the shader variant these settings need."""
        defines = [("MODE_" + self.mode.upper(), "1")]
        if self.mode == "composite" and self.early_termination > 0:
            defines.append(("EARLY_TERMINATION", "1"))
        if self.mode == "composite" and not self.opacity_correction:
            defines.append(("NO_OPACITY_CORRECTION", "1"))
        if self.mode == "composite" and self.pre_integration:
            defines.append(("PRE_INTEGRATION", "1"))
        elif self.mode == "composite" and self.pre_classification:
            defines.append(("PRE_CLASSIFICATION", "1"))
        # Several surfaces cross both ways: a crossing just before a skipped brick would be lost.
        if (
            self.mode in ("composite", "iso", "dvt")
            and self.empty_skip
            and not (self.mode == "iso" and self.isosurfaces)
        ):
            defines.append(("EMPTY_SKIP", "1"))
        if self.mode in ("mip", "minip") and self.empty_skip:
            defines.append(("RANGE_SKIP", "1"))
            if self.projection_bound:
                defines.append(("PROJECTION_BOUND", "1"))
        if self.mode == "iso" and self.isosurfaces:
            defines.append(("ISO_SURFACES", str(len(self.isosurfaces))))
        if self.mode == "iso" and (self.shading or self.output_normals):
            defines.append(("SHADING", "1"))
            if self.output_normals:
                defines.append(("OUTPUT_NORMALS", "1"))
        if self.shaded is not None:
            defines.append(("SHADED", "1"))
            if self.shaded.gradient == "texture":  # 'auto' is resolved per volume when drawn
                defines.append(("GRADIENT_TEXTURE", "1"))
            if self.shaded.gradient_modulation:
                defines.append(("GRADIENT_MODULATION", "1"))
            if self.shaded.light_direction is None:
                defines.append(("HEADLIGHT", "1"))
            if self.output_normals:
                defines.append(("OUTPUT_NORMALS", "1"))
        if self.lit is not None:
            defines.append(("LIT_LIGHTS", str(len(self.lit.lights))))
            if self.lit.ambient:
                defines.append(("AMBIENT", "1"))
        if self.jitter and self.mode not in FIRST_HIT_MODES:
            defines.append(("JITTER", "1"))
        if self.clip_planes:
            defines.append(("CLIP_PLANES", str(len(self.clip_planes))))
        return tuple(defines)


def box_clip_planes(lo, hi) -> tuple:
    """The six planes that keep the world-space box [lo, hi] (axis-aligned)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    planes = []
    for axis in range(3):
        n = np.zeros(3)
        n[axis] = 1.0
        planes.append((*n, -lo[axis]))
        planes.append((*(-n), hi[axis]))
    return tuple(planes)


def texture_box_planes(tex_to_world: np.ndarray, lo, hi) -> tuple:
    """World-space planes keeping the part of a volume between fractions ``lo`` and
    ``hi`` (each (3,), in [0, 1]) of its own box, whatever its orientation."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    inverse_t = np.linalg.inv(tex_to_world[:3, :3]).T
    planes = []
    for axis in range(3):
        for sign, bound in ((1.0, lo[axis]), (-1.0, hi[axis])):
            n_tex = np.zeros(3)
            n_tex[axis] = sign
            n_world = inverse_t @ n_tex  # n_tex . q - sign*bound >= 0 with q = M^-1 (p - t)
            planes.append((*n_world, -sign * bound - n_world @ tex_to_world[:3, 3]))
    return tuple(planes)
