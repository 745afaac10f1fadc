"""Light in the preview, as typed values: the shading of direct volume rendering and the
lights of the lit (single-scattering) preview.

Shaded composite (``Shading``): each sample's TF colour c is lit Blinn-Phong style from
the field's gradient g (the normal n = -g / |g|, turned to face the viewer):
``c' = c (ambient + diffuse max(n.l, 0)) + specular max(n.h, 0)^shininess``, l the light
direction (towards the light; the headlight's is the view direction), h = (l + v) / |l + v|.
With ``gradient_modulation`` the lit colour is mixed in by w = min(|g| h_min / (0.05 S), 1)
(h_min the smallest voxel, S the TF's value span): flat regions keep their unlit colour,
a change of 5 % of the span per voxel is fully lit.

Lit preview (``Lights``): single scattering of sun and point lights with volumetric
shadows, as Cycles renders the scattering style with no volume bounces. At a point with
albedo a (the TF colour) and extinction sigma, towards the eye along w_o:
``S = a (sum_l E_l T_l(p) p_HG(w_l . w_o) + W T_amb(p))``, emitted as c = S in the
emission-absorption sum. E_l: a sun's irradiance (Blender's Strength, W/m^2), a point
light's intensity P / (4 pi) over the squared distance (P its Power, W, the convention
Cycles and the Mitsuba check share); T_l: transmittance
from p to the light; w_l: the light's direction of travel at p; p_HG: the Henyey-Greenstein
phase, ``(1 - g^2) / (4 pi (1 + g^2 - 2 g cos)^1.5)``; W: the world's constant radiance,
scattered with T_amb, the transmittance towards the six faces of the volume's box (along its
own axes a, where sums replace marches) averaged with weights p_HG(-a . w_o), normalised
(exact for an unshadowed world; a six-point quadrature of the shadowed sphere otherwise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import VolVizError

# auto: the texture while it fits GRADIENT_TEXTURE_BUDGET (faster at 256^3 on llvmpipe:
# docs/benchmarks.md), else on the fly; central: central differences at every sample;
# texture: a precomputed RGBA16F gradient texture (8 bytes a voxel).
GRADIENT_METHODS = ("auto", "central", "texture")
GRADIENT_TEXTURE_BUDGET = 256 * 2**20  # bytes: up to ~320^3 voxels


def gradient_method(requested: str, voxels: int) -> str:
    """The gradient method drawn for a volume of ``voxels`` voxels ('auto' resolved)."""
    if requested != "auto":
        return requested
    return "texture" if 8 * voxels <= GRADIENT_TEXTURE_BUDGET else "central"


MAX_LIGHTS = 3  # lights with shadows (channels of one RGBA texture; the world's have two of their own)
LIGHT_KINDS = ("sun", "point")
GRADIENT_FULL_SPAN = 0.05  # fraction of the TF span per voxel that is fully lit (modulation)
DEFAULT_SHADOW_RESOLUTION = 64  # shadow voxels along the volume's longest axis


@dataclass(frozen=True)
class Shading:
    """Blinn-Phong shading of the composite. light_direction : None for a headlight (from
    the eye), else the world direction towards the light (a sun's -Z)."""

    ambient: float = 0.3
    diffuse: float = 0.7
    specular: float = 0.3
    shininess: float = 32.0
    light_direction: tuple | None = None
    gradient: str = "auto"
    gradient_modulation: bool = True

    def __post_init__(self):
        if self.gradient not in GRADIENT_METHODS:
            raise VolVizError(
                f"gradient method {self.gradient!r}: one of {', '.join(GRADIENT_METHODS)}", element="shading"
            )
        for name in ("ambient", "diffuse", "specular"):
            if not 0.0 <= getattr(self, name) < 1e3:
                raise VolVizError(f"{name} must be >= 0", element="shading")
        if not 0.0 < self.shininess <= 1e4:
            raise VolVizError("shininess must be in (0, 1e4]", element="shading")
        if self.light_direction is not None:
            object.__setattr__(self, "light_direction", _unit(self.light_direction, "shading light direction"))


@dataclass(frozen=True)
class Light:
    """kind : 'sun' (vector = its direction of travel, rgb = its irradiance, W/m^2, Blender's
    Strength times the colour) or 'point' (vector = its position, rgb = its radiant intensity,
    W/sr: Blender's Power / (4 pi) times the colour), linear RGB."""

    kind: str
    vector: tuple
    rgb: tuple = (1.0, 1.0, 1.0)

    def __post_init__(self):
        if self.kind not in LIGHT_KINDS:
            raise VolVizError(f"light kind {self.kind!r}: one of {', '.join(LIGHT_KINDS)}", element="lights")
        vector = tuple(float(v) for v in self.vector)
        if len(vector) != 3 or not np.all(np.isfinite(vector)):
            raise VolVizError("a light's vector is three finite numbers", element="lights")
        if self.kind == "sun":
            vector = _unit(vector, "sun direction")
        object.__setattr__(self, "vector", vector)
        rgb = tuple(float(c) for c in np.broadcast_to(self.rgb, 3))
        if not all(np.isfinite(c) and c >= 0 for c in rgb):
            raise VolVizError("a light's strength is finite and >= 0", element="lights")
        object.__setattr__(self, "rgb", rgb)

    @property
    def radiant(self) -> np.ndarray:
        return np.asarray(self.rgb)


@dataclass(frozen=True)
class Lights:
    """What lights a scattering volume in the lit preview: up to MAX_LIGHTS lights with
    shadows, the world's constant radiance, the HG anisotropy, the shadow volume's resolution."""

    lights: tuple = ()
    world: tuple = (0.0, 0.0, 0.0)
    anisotropy: float = 0.0
    shadow_resolution: int = DEFAULT_SHADOW_RESOLUTION

    def __post_init__(self):
        if len(self.lights) > MAX_LIGHTS:
            raise VolVizError(
                f"the lit preview shadows up to {MAX_LIGHTS} lights ({len(self.lights)} given)", element="lights"
            )
        if not -1.0 < self.anisotropy < 1.0:
            raise VolVizError("anisotropy must be in (-1, 1)", element="lights")
        world = tuple(float(c) for c in self.world)
        if len(world) != 3 or not all(np.isfinite(c) and c >= 0 for c in world):
            raise VolVizError("the world colour is three finite numbers >= 0", element="lights")
        object.__setattr__(self, "world", world)
        if not 4 <= int(self.shadow_resolution) <= 512:
            raise VolVizError("shadow resolution must be in [4, 512]", element="lights")

    @property
    def ambient(self) -> bool:
        """The world lights the volume (else its directions are not marched at all)."""
        return max(self.world) > 0.0


def _unit(vector, what: str) -> tuple:
    v = np.asarray(vector, dtype=np.float64)
    norm = float(np.linalg.norm(v)) if v.shape == (3,) else 0.0
    if not (np.isfinite(norm) and norm > 0):
        raise VolVizError(f"{what} must be a non-zero 3-vector", element="lights")
    return tuple(float(c) for c in v / norm)


def henyey_greenstein(cos_theta, g: float):
    """The HG phase function (per steradian) at the cosine between the directions of travel."""
    cos_theta = np.asarray(cos_theta, dtype=np.float64)
    return (1.0 - g * g) / (4.0 * math.pi * (1.0 + g * g - 2.0 * g * cos_theta) ** 1.5)


def shadow_shape(shape, resolution: int) -> tuple[int, int, int]:
    """The shadow volume's grid: ``resolution`` along the longest axis, the others in
    proportion, never finer than the volume itself."""
    longest = max(shape)
    scale = min(1.0, resolution / longest)
    return tuple(max(2, min(int(n), round(n * scale))) for n in shape)


def parse_light(text: str) -> Light:
    """A light of the command line, white: ``sun:DX,DY,DZ[,STRENGTH]`` (its direction of
    travel; irradiance, default 1 W/m^2) or ``point:X,Y,Z[,POWER]`` (Blender's Power, default
    100 W, as a radiant intensity POWER / 4 pi W/sr)."""
    kind, _, rest = text.partition(":")
    try:
        numbers = [float(v) for v in rest.split(",")]
    except ValueError:
        numbers = []
    if kind not in LIGHT_KINDS or len(numbers) not in (3, 4):
        raise VolVizError(f"{text!r}: a light is sun:DX,DY,DZ[,STRENGTH] or point:X,Y,Z[,POWER]", element="--light")
    strength = numbers[3] if len(numbers) == 4 else (1.0 if kind == "sun" else 100.0)
    return Light(kind, tuple(numbers[:3]), strength / (4.0 * math.pi) if kind == "point" else strength)
