"""The transfer function (TF): the single source of truth for colour and extinction.

A TF maps a field value to an RGB colour and an extinction coefficient
sigma (1/metre). Values are first normalised to
``u = (v - vmin) / (vmax - vmin)`` (or, on a log scale,
``u = (log v - log vmin) / (log vmax - log vmin)``, values <= 0 mapping to
u = 0) and clamped to [0, 1]; colour and extinction are piecewise linear in
u between control points. The preview's LUT texture, the Cycles material and
the Mitsuba medium are all derived from one TransferFunction, and it is
saved and loaded as JSON (``to_json`` / ``from_json``).

What the colour means depends on the render style: in emission-absorption
(the preview's composite mode) it is the emitted colour per unit extinction,
so a homogeneous slab of length L shows ``c * (1 - exp(-sigma L))``; in a
scattering render it is the single-scattering albedo.
"""

from __future__ import annotations

import colorsys
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import color_maps, defaults
from .color_space import srgb_to_linear
from .errors import VolVizError

LUT_SIZE = 256
JSON_VERSION = 1
# Smallest positive value a log-scale TF looks at (values below map to u = 0).
LOG_FLOOR = 1e-37  # above float32 denormals, so GPU, Cycles and numpy agree


def _check_points(label: str, points) -> None:
    us = [float(u) for u, _ in points]
    if not us or any(b < a for a, b in zip(us, us[1:], strict=False)) or us[0] < 0 or us[-1] > 1:
        raise VolVizError(f"{label} points need ascending positions in [0, 1], got {us}", element="transfer function")


@dataclass(frozen=True)
class TransferFunction:
    """value_range : (vmin, vmax) of the field, vmax > vmin (> 0 on a log scale)
    color_points : ((u, (r, g, b)), ...) with u ascending in [0, 1], colours >= 0
    extinction_points : ((u, sigma), ...) with u ascending in [0, 1], sigma >= 0 in 1/m
    log_scale : normalise log10 of the value instead of the value
    """

    value_range: tuple[float, float]
    color_points: tuple[tuple[float, tuple[float, float, float]], ...]
    extinction_points: tuple[tuple[float, float], ...]
    log_scale: bool = False

    def __post_init__(self):
        vmin, vmax = (float(v) for v in self.value_range)
        if not (np.isfinite(vmin) and np.isfinite(vmax)) or vmax <= vmin:
            raise VolVizError(
                f"value range must be finite with max > min, got {(vmin, vmax)}", element="transfer function"
            )
        if self.log_scale and vmin <= 0:
            raise VolVizError(f"a log-scale value range must be > 0, got {(vmin, vmax)}", element="transfer function")
        object.__setattr__(self, "value_range", (vmin, vmax))
        _check_points("colour", self.color_points)
        _check_points("extinction", self.extinction_points)
        for u, sigma in self.extinction_points:
            if not np.isfinite(sigma) or sigma < 0:
                raise VolVizError(
                    f"extinction at u={u} must be finite and >= 0, got {sigma}", element="transfer function"
                )
        for u, rgb in self.color_points:
            if len(rgb) != 3 or not all(np.isfinite(c) and c >= 0 for c in rgb):
                raise VolVizError(
                    f"colour at u={float(u)} must be 3 finite values >= 0, got {[float(c) for c in rgb]}",
                    element="transfer function",
                )
        object.__setattr__(
            self, "color_points", tuple((float(u), tuple(float(c) for c in rgb)) for u, rgb in self.color_points)
        )
        object.__setattr__(self, "extinction_points", tuple((float(u), float(s)) for u, s in self.extinction_points))

    # -- evaluation -----------------------------------------------------------------
    @property
    def normalisation(self) -> tuple[float, float]:
        """(offset, scale) with u = (x - offset) * scale, x the value or its log10."""
        vmin, vmax = self.value_range
        if self.log_scale:
            lo, hi = np.log10(vmin), np.log10(vmax)
            return float(lo), float(1.0 / (hi - lo))
        return vmin, 1.0 / (vmax - vmin)

    def normalise(self, values) -> np.ndarray:
        """u in [0, 1] for field values (clamped)."""
        x = np.asarray(values, dtype=np.float64)
        if self.log_scale:
            x = np.log10(np.maximum(x, LOG_FLOOR))
        offset, scale = self.normalisation
        return np.clip((x - offset) * scale, 0.0, 1.0)

    def color_at(self, u) -> np.ndarray:
        """(..., 3) colour at normalised positions u."""
        us = np.array([p for p, _ in self.color_points])
        rgb = np.array([c for _, c in self.color_points], dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        return np.stack([np.interp(u, us, rgb[:, c]) for c in range(3)], axis=-1)

    def extinction_at(self, u) -> np.ndarray:
        """sigma (1/m) at normalised positions u."""
        us = np.array([p for p, _ in self.extinction_points])
        sig = np.array([s for _, s in self.extinction_points], dtype=np.float64)
        return np.interp(np.asarray(u, dtype=np.float64), us, sig)

    def classify(self, values) -> tuple[np.ndarray, np.ndarray]:
        """(colour (..., 3), sigma (...)) for field values."""
        u = self.normalise(values)
        return self.color_at(u), self.extinction_at(u)

    @property
    def max_extinction(self) -> float:
        return max(s for _, s in self.extinction_points)

    def lut(self, size: int = LUT_SIZE) -> np.ndarray:
        """(size, 4) float32 table: RGB colour and sigma at u = i / (size - 1).

        Sampled with linear filtering at texel centres, ``(u (size-1) + 1/2) / size``,
        the table reproduces the piecewise-linear TF exactly at its samples.
        """
        u = np.linspace(0.0, 1.0, size)
        table = np.empty((size, 4), dtype=np.float32)
        table[:, :3] = self.color_at(u)
        table[:, 3] = self.extinction_at(u)
        return table

    # -- JSON -----------------------------------------------------------------------
    def as_dict(self) -> dict:
        return {
            "volviz_transfer_function": JSON_VERSION,
            "value_range": list(self.value_range),
            "log_scale": self.log_scale,
            "color_points": [[u, list(rgb)] for u, rgb in self.color_points],
            "extinction_points": [[u, s] for u, s in self.extinction_points],
        }

    def to_json(self, path) -> Path:
        path = Path(path)
        path.write_text(json.dumps(self.as_dict(), indent=2) + "\n")
        return path

    @classmethod
    def from_dict(cls, data: dict, path=None) -> TransferFunction:
        try:
            if data.get("volviz_transfer_function") != JSON_VERSION:
                raise KeyError("volviz_transfer_function")
            return cls(
                tuple(data["value_range"]),
                tuple((u, tuple(rgb)) for u, rgb in data["color_points"]),
                tuple((u, s) for u, s in data["extinction_points"]),
                bool(data.get("log_scale", False)),
            )
        except (KeyError, TypeError, ValueError) as err:
            raise VolVizError(
                f"not a VolViz transfer function (missing or bad {err})", path=path, element="transfer function"
            ) from None
        except VolVizError as err:
            raise VolVizError(err.reason, path=path, element="transfer function") from None

    @classmethod
    def from_json(cls, path) -> TransferFunction:
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise VolVizError("file not found", path=path) from None
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise VolVizError(f"not valid JSON ({err})", path=path) from None
        if not isinstance(data, dict):
            raise VolVizError("not a VolViz transfer function (expected a JSON object)", path=path)
        return cls.from_dict(data, path)


# -- presets ----------------------------------------------------------------------------
# Each preset is colour points and relative extinction points (0..1), scaled
# by the user's maximum extinction. Positions are normalised values u. Colours
# are written as display (sRGB) colours and linearised once, here: the TF, the
# preview's LUT and the Cycles material hold scene-linear values, and an image
# written as sRGB shows the colours given.

LINEAR_RAMP = ((0.0, 0.0), (1.0, 1.0))


def _linear_points(srgb_points):
    return tuple((u, tuple(float(c) for c in srgb_to_linear(rgb))) for u, rgb in srgb_points)


# CT over -1000..2000 HU: air clear, skin/soft tissue (about -100..100 HU,
# u 0.30..0.37) faint and skin-coloured, bone (>= 300 HU, u >= 0.43) dense and ivory.
CT_SKIN_BONE_COLORS = _linear_points(
    (
        (0.0, (0.0, 0.0, 0.0)),
        (0.30, (0.80, 0.55, 0.45)),
        (0.37, (0.90, 0.65, 0.55)),
        (0.43, (0.95, 0.92, 0.85)),
        (1.0, (1.0, 1.0, 0.95)),
    )
)
CT_SKIN_BONE_EXTINCTION = ((0.0, 0.0), (0.29, 0.0), (0.33, 0.05), (0.37, 0.05), (0.40, 0.0), (0.43, 0.3), (1.0, 1.0))
CT_RANGE = (-1000.0, 2000.0)
# MRI: dark fluid clear, tissue warm grey rising to white.
MRI_COLORS = _linear_points(
    ((0.0, (0.0, 0.0, 0.0)), (0.35, (0.55, 0.45, 0.40)), (0.7, (0.90, 0.85, 0.80)), (1.0, (1.0, 1.0, 1.0)))
)
MRI_EXTINCTION = ((0.0, 0.0), (0.15, 0.0), (0.5, 0.4), (1.0, 1.0))

# Presets named after a colour map take its colours (``core.color_maps``, from
# matplotlib) with a linear extinction ramp; "grey_ramp" is the grey map.
MAP_PRESETS = {
    "grey_ramp": "gray",
    "cool_to_warm": "coolwarm",
    "viridis": "viridis",
    "magma": "magma",
    "inferno": "inferno",
    "plasma": "plasma",
    "cividis": "cividis",
    "turbo": "turbo",
    "rdbu": "rdbu",
}
PRESET_POINTS = {name: (color_maps.color_points(cmap), LINEAR_RAMP) for name, cmap in MAP_PRESETS.items()}
PRESET_POINTS["ct_skin_bone"] = (CT_SKIN_BONE_COLORS, CT_SKIN_BONE_EXTINCTION)
PRESET_POINTS["mri"] = (MRI_COLORS, MRI_EXTINCTION)
GREY = PRESET_POINTS["grey_ramp"][0]
COOL_TO_WARM = PRESET_POINTS["cool_to_warm"][0]
PRESET_LABELS = {
    "grey_ramp": "Grey Ramp",
    "cool_to_warm": "Cool to Warm (CFD)",
    "viridis": "Viridis",
    "magma": "Magma",
    "inferno": "Inferno",
    "plasma": "Plasma",
    "cividis": "Cividis",
    "turbo": "Turbo",
    "rdbu": "Red to Blue (diverging)",
    "ct_skin_bone": "CT Skin and Bone",
    "mri": "MRI",
}
# Presets whose value range is a property of the modality (Hounsfield units).
PRESET_RANGES = {"ct_skin_bone": CT_RANGE}
# ``<preset>_r``: the preset's colours reversed (its extinction kept).
REVERSED = color_maps.REVERSED


def preset_names(with_reversed: bool = True) -> tuple[str, ...]:
    """Every preset's name, and (for the command line) each reversed."""
    return tuple(PRESET_POINTS) + (tuple(n + REVERSED for n in PRESET_POINTS) if with_reversed else ())


def preset_range(name: str) -> tuple[float, float] | None:
    """The value range a preset (or its reversal) brings, where it has one (Hounsfield units)."""
    return PRESET_RANGES.get(name) or PRESET_RANGES.get(name.removesuffix(REVERSED))


def reversed_colors(color_points):
    """Colour points mirrored in u (u -> 1 - u)."""
    return tuple((1.0 - u, rgb) for u, rgb in reversed(tuple(color_points)))


def preset_points(name: str):
    """(colour points, relative extinction points) of a preset, ``<preset>_r`` reversed."""
    base = name[: -len(REVERSED)] if name.endswith(REVERSED) and name[: -len(REVERSED)] in PRESET_POINTS else name
    if base not in PRESET_POINTS:
        raise VolVizError(
            f"unknown preset {name!r} (known: {', '.join(PRESET_POINTS)}, each also with {REVERSED})",
            element="transfer function",
        )
    colors, extinction = PRESET_POINTS[base]
    return (reversed_colors(colors) if base != name else colors), extinction


def from_relative(
    value_range, color_points, relative_extinction, sigma_max: float, log_scale: bool = False
) -> TransferFunction:
    """A TF from colour points and extinction points relative to ``sigma_max`` (1/m)."""
    return TransferFunction(
        tuple(value_range),
        tuple(color_points),
        tuple((u, float(r) * sigma_max) for u, r in relative_extinction),
        log_scale,
    )


def preset(name: str, value_range, sigma_max: float, log_scale: bool = False) -> TransferFunction:
    colors, extinction = preset_points(name)
    return from_relative(value_range, colors, extinction, sigma_max, log_scale)


def ramp(value_range, sigma_max: float, color=(1.0, 1.0, 1.0)) -> TransferFunction:
    """Constant colour, extinction rising linearly from 0 at vmin to sigma_max at vmax."""
    return TransferFunction(
        tuple(value_range), ((0.0, tuple(color)), (1.0, tuple(color))), ((0.0, 0.0), (1.0, float(sigma_max)))
    )


def constant(value_range, sigma: float, color=(1.0, 1.0, 1.0)) -> TransferFunction:
    """Same colour and extinction for every value (homogeneous media, analytic tests)."""
    return TransferFunction(
        tuple(value_range), ((0.0, tuple(color)), (1.0, tuple(color))), ((0.0, float(sigma)), (1.0, float(sigma)))
    )


def cool_to_warm(value_range, sigma_max: float) -> TransferFunction:
    """CFD-style colour map with a linear extinction ramp."""
    return preset("cool_to_warm", value_range, sigma_max)


# -- feature bands ----------------------------------------------------------------------


@dataclass(frozen=True)
class FeatureBand:
    """One feature of interest, as in the seed system's band editor.

    centre, width : the band's span in normalised value u (centre +- width/2)
    hue_scale, hue_shift : colour from the HSV hue bar, hue = shift + scale * t
        with t running 0..1 across the band (full saturation and value)
    opacity : constant relative extinction inside the band (0..1, times sigma_max)
    """

    centre: float
    width: float
    hue_scale: float = 1.0
    hue_shift: float = 0.0
    opacity: float = 1.0

    def __post_init__(self):
        if not (np.isfinite(self.centre) and np.isfinite(self.width)) or self.width <= 0:
            raise VolVizError(
                f"a band needs a finite centre and a width > 0, got {self.centre}, {self.width}",
                element="transfer function band",
            )
        if not 0.0 <= self.opacity <= 1.0:
            raise VolVizError(f"band opacity must be in [0, 1], got {self.opacity}", element="transfer function band")


def merge_bands(
    bands, value_range, sigma_max: float, size: int = LUT_SIZE, log_scale: bool = False
) -> TransferFunction:
    """Merge bands into one table TF sampled at ``size`` positions.

    Where bands overlap, extinctions add (clamped at sigma_max) and colours
    mix weighted by each band's extinction; outside every band the medium is
    clear. The table is the single TF the LUT, Cycles and Mitsuba use.
    """
    if not bands:
        raise VolVizError("merging bands needs at least one band", element="transfer function band")
    u = np.linspace(0.0, 1.0, size)
    weight = np.zeros(size)
    color = np.zeros((size, 3))
    for band in bands:
        lo = band.centre - band.width / 2.0
        t = (u - lo) / band.width
        inside = (t >= 0.0) & (t <= 1.0)
        hue = np.mod(band.hue_shift + band.hue_scale * t[inside], 1.0)
        rgb = np.array([colorsys.hsv_to_rgb(h, 1.0, 1.0) for h in hue]).reshape(-1, 3)
        weight[inside] += band.opacity
        color[inside] += band.opacity * rgb
    mixed = np.divide(color, weight[:, None], out=np.zeros_like(color), where=weight[:, None] > 0)
    extinction = np.minimum(weight, 1.0) * sigma_max
    return TransferFunction(
        tuple(value_range),
        tuple((float(a), tuple(c)) for a, c in zip(u, mixed, strict=True)),
        tuple((float(a), float(s)) for a, s in zip(u, extinction, strict=True)),
        log_scale,
    )


# -- defaults ---------------------------------------------------------------------------

# Default optical depth across the volume's largest world extent at the top of
# the value range: dense enough to show structure, thin enough to see inside.
DEFAULT_OPTICAL_DEPTH = 8.0


def default_extinction(world_extent: float) -> float:
    """sigma_max (1/m) giving DEFAULT_OPTICAL_DEPTH across ``world_extent`` metres."""
    return DEFAULT_OPTICAL_DEPTH / world_extent


def default_range(values) -> tuple[float, float]:
    """The data's min and max; constant data gets a range ending at its value (so it shows)."""
    values = np.asarray(values)
    vmin, vmax = float(values.min()), float(values.max())
    if vmax <= vmin:
        vmin = vmax - max(1.0, abs(vmax))
    return vmin, vmax


def default_for(values, sigma_max: float, preset_name: str = defaults.PRESET) -> TransferFunction:
    """A preset TF spanning the data's range (or the preset's own, e.g. Hounsfield units)."""
    value_range = preset_range(preset_name) or default_range(values)
    return preset(preset_name, value_range, sigma_max)
