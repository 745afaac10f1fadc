"""Legends: a colour bar of a transfer function with value ticks, its field's name and
units, and a scale bar in world units, drawn as one RGBA image.

The same image is drawn in the viewport (``addon.legend_overlay``) and composited into
rendered stills and animation frames (``composite_linear``), so the two show the same
legend. Pixels are display (sRGB) colours with straight alpha: the bar at value v shows
the TF's colour at v as an sRGB image shows it (``linear_to_srgb(tf.color_at(u))``).

The bar runs upwards from Min (bottom) to Max (top): bar row r (0 at the bar's top)
shows u = 1 - (r + 1/2) / L for a bar L rows long, and a tick at value v sits at
y = top + (1 - u(v)) L (pixel edges; row centres at + 1/2), u(v) as the TF normalises
(linear or log10). Text is drawn with Pillow's bundled FreeType font.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .color_space import linear_to_srgb, srgb_to_linear
from .errors import VolVizError
from .transfer_function import TransferFunction

CORNERS = ("top_right", "top_left", "bottom_right", "bottom_left")
# The scale bar sits in the corner below (or above) the colour bar's.
OPPOSITE_CORNER = {"top_right": "bottom_right", "top_left": "bottom_left", "bottom_right": "top_right",
                   "bottom_left": "top_left"}  # fmt: skip
TEXT = (1.0, 1.0, 1.0, 1.0)
BACKGROUND = (0.0, 0.0, 0.0, 0.45)


# -- ticks -------------------------------------------------------------------------------------


def _nice(x: float, round_to: bool) -> float:
    """Heckbert's nice number: 1, 2, 5 or 10 times a power of ten near ``x``."""
    exponent = math.floor(math.log10(x))
    f = x / 10.0**exponent
    if round_to:
        nice = 1.0 if f < 1.5 else 2.0 if f < 3.0 else 5.0 if f < 7.0 else 10.0
    else:
        nice = 1.0 if f <= 1.0 else 2.0 if f <= 2.0 else 5.0 if f <= 5.0 else 10.0
    return nice * 10.0**exponent


def linear_ticks(vmin: float, vmax: float, target: int = 6) -> tuple[float, ...]:
    """Round values in [vmin, vmax], about ``target`` of them, a nice step apart."""
    step = _nice((vmax - vmin) / max(target - 1, 1), True)
    first, last = math.ceil(vmin / step - 1e-9), math.floor(vmax / step + 1e-9)
    digits = max(0, -math.floor(math.log10(step)) + 1)
    return tuple(round(k * step, digits + 6) for k in range(first, last + 1))


def log_ticks(vmin: float, vmax: float, target: int = 6) -> tuple[float, ...]:
    """Powers of ten in [vmin, vmax] (every k-th when there are many); 1-2-5 steps within
    a decade or two."""
    lo, hi = math.log10(vmin), math.log10(vmax)
    first, last = math.ceil(lo - 1e-9), math.floor(hi + 1e-9)
    decades = list(range(first, last + 1))
    if len(decades) >= 2:
        every = int(_nice(len(decades) / target, True)) if len(decades) > target else 1
        chosen = [e for e in decades if e % every == 0]
        return tuple(10.0**e for e in (chosen if len(chosen) >= 2 else decades[:: max(every, 1)]))
    ticks = [m * 10.0**e for e in range(first - 1, last + 1) for m in (1.0, 2.0, 5.0)]
    ticks = [t for t in ticks if vmin * (1 - 1e-9) <= t <= vmax * (1 + 1e-9)]
    return tuple(ticks) if len(ticks) >= 2 else linear_ticks(vmin, vmax, target)


def ticks_of(tf: TransferFunction, target: int = 6) -> tuple[float, ...]:
    vmin, vmax = tf.value_range
    return log_ticks(vmin, vmax, target) if tf.log_scale else linear_ticks(vmin, vmax, target)


def tick_label(value: float, ticks, log_scale: bool = False) -> str:
    """A tick's text: as many decimals as the ticks' spacing needs, exponents when large or
    small; on a log scale each value by itself (0.01, 100, 1e-5)."""
    if value == 0:
        return "0"
    if log_scale:
        exponent = math.log10(abs(value))
        if abs(exponent - round(exponent)) < 1e-9 and abs(round(exponent)) >= 3:
            return f"1e{round(exponent)}"
        return f"{value:.3g}"
    spread = max(abs(t) for t in ticks)
    if spread >= 1e5 or spread < 1e-3:
        return f"{value:.3g}".replace("e+0", "e").replace("e-0", "e-").replace("e+", "e")
    steps = np.diff(sorted(ticks)) if len(ticks) > 1 else [abs(value)]
    decimals = max(0, -math.floor(math.log10(min(steps))))
    return f"{value:.{decimals}f}"


# -- the image ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Legend:
    """rgba : (height, width, 4) float32 sRGB, straight alpha, row 0 at the top.
    bar : (x0, top, x1, bottom) of the colour bar in pixels (edges).
    ticks : ((value, label, y), ...) with y the tick's pixel coordinate (an edge position).
    """

    rgba: np.ndarray
    bar: tuple[int, int, int, int]
    ticks: tuple[tuple[float, str, float], ...]

    @property
    def size(self) -> tuple[int, int]:
        return self.rgba.shape[1], self.rgba.shape[0]


def _font(size: int):
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def color_bar(
    tf: TransferFunction, title: str = "", length: int = 200, thickness: int = 16, font_size: int = 13
) -> Legend:
    """A vertical colour bar ``length`` pixels long with ticks, labels and a title."""
    from PIL import Image, ImageDraw

    if length < 16 or thickness < 2 or font_size < 4:
        raise VolVizError(
            f"a colour bar needs length >= 16, thickness >= 2, font size >= 4 px, got {length}, {thickness}, "
            f"{font_size}",
            element="legend",
        )
    font = _font(font_size)
    ticks = ticks_of(tf)
    labels = [tick_label(v, ticks, tf.log_scale) for v in ticks]
    pad = max(4, font_size // 2)
    label_w = max((font.getbbox(s)[2] for s in labels), default=0)
    title_h = font_size + pad if title else 0
    title_w = font.getbbox(title)[2] if title else 0
    x0, top = pad, pad + title_h + font_size // 2
    width = max(x0 + thickness + 4 + 3 + label_w + pad, title_w + 2 * pad)
    height = top + length + font_size // 2 + pad
    image = Image.new("RGBA", (width, height), tuple(int(round(c * 255)) for c in BACKGROUND))
    draw = ImageDraw.Draw(image)
    text = tuple(int(c * 255) for c in TEXT)
    if title:
        draw.text((pad, pad), title, font=font, fill=text)
    placed = []
    for value, label in zip(ticks, labels, strict=True):
        y = top + (1.0 - float(tf.normalise(value))) * length
        row = min(int(math.floor(y)), top + length - 1)
        draw.line([(x0 + thickness, row), (x0 + thickness + 4, row)], fill=text)
        box = font.getbbox(label)
        draw.text((x0 + thickness + 7, y - (box[1] + box[3]) / 2.0), label, font=font, fill=text)
        placed.append((float(value), label, float(y)))
    rgba = np.asarray(image, dtype=np.float32) / 255.0
    u = 1.0 - (np.arange(length) + 0.5) / length
    rgba[top : top + length, x0 : x0 + thickness, :3] = linear_to_srgb(tf.color_at(u))[:, None, :]
    rgba[top : top + length, x0 : x0 + thickness, 3] = 1.0
    return Legend(rgba, (x0, top, x0 + thickness, top + length), tuple(placed))


def view_depth(camera_to_world, point) -> float:
    """Distance along the view axis (-z of the camera) from the camera to ``point``."""
    c2w = np.asarray(camera_to_world, dtype=np.float64)
    return max(float(np.dot(np.asarray(point) - c2w[:3, 3], -c2w[:3, 2])), 1e-9)


def world_per_pixel(camera, depth: float) -> float:
    """World units one pixel spans at ``depth`` (distance along the view axis; any for an
    orthographic camera) across the image's width."""
    p = np.asarray(camera.projection)
    scale = 2.0 / (p[0, 0] * camera.width)
    return scale if p[3, 3] == 1.0 else scale * depth


# SI prefixes for lengths under a centimetre (a microscope's micrometres, a cryo-EM map's
# nanometres), largest first; longer ones are shown in metres as they are. Micrometres are
# "um": Pillow's default font (the legends') has no glyph for the micro sign.
METRE_PREFIXES = ((1e-3, "mm"), (1e-6, "um"), (1e-9, "nm"), (1e-12, "pm"))


def length_label(length: float, unit: str = "m") -> str:
    """A scale bar's text: in metres with an SI prefix below 1 cm ("500 nm", "2 um"),
    otherwise the length as a tick label with its unit."""
    if unit == "m" and 0 < length < 1e-2:
        factor, name = next(((f, n) for f, n in METRE_PREFIXES if length >= f * (1 - 1e-9)), METRE_PREFIXES[-1])
        return f"{length / factor:.3g} {name}"
    return f"{tick_label(length, [length])} {unit}".strip()


def scale_bar(units_per_pixel: float, unit: str = "m", target_px: int = 120, font_size: int = 13) -> Legend:
    """A bar of the longest 1-2-5 world length up to ``target_px`` pixels, labelled
    (``ticks`` holds (length, label, its width in pixels))."""
    from PIL import Image, ImageDraw

    if not (np.isfinite(units_per_pixel) and units_per_pixel > 0):
        raise VolVizError(
            f"a scale bar needs a finite world size per pixel > 0, got {units_per_pixel}", element="legend"
        )
    wanted = target_px * units_per_pixel
    exponent = math.floor(math.log10(wanted))
    mantissa = wanted / 10.0**exponent
    length = (5.0 if mantissa >= 5.0 else 2.0 if mantissa >= 2.0 else 1.0) * 10.0**exponent  # 1-2-5, not longer
    px = length / units_per_pixel
    label = length_label(length, unit)
    font = _font(font_size)
    pad = max(4, font_size // 2)
    bar_px = max(int(round(px)), 1)
    width = max(bar_px, font.getbbox(label)[2]) + 2 * pad
    height = pad + font_size + 4 + 4 + pad
    image = Image.new("RGBA", (width, height), tuple(int(round(c * 255)) for c in BACKGROUND))
    draw = ImageDraw.Draw(image)
    draw.text((pad, pad), label, font=font, fill=tuple(int(c * 255) for c in TEXT))
    y = pad + font_size + 4
    draw.rectangle([pad, y, pad + bar_px - 1, y + 3], fill=tuple(int(c * 255) for c in TEXT))
    return Legend(np.asarray(image, dtype=np.float32) / 255.0, (pad, y, pad + bar_px, y + 4), ((length, label, px),))


# -- placing it --------------------------------------------------------------------------------


def placement(image_size, legend_size, corner: str, margin: int = 12) -> tuple[int, int]:
    """(x, y) of the legend's top-left pixel in an image (row 0 at the top)."""
    if corner not in CORNERS:
        raise VolVizError(f"unknown corner {corner!r} (known: {', '.join(CORNERS)})", element="legend")
    (w, h), (lw, lh) = image_size, legend_size
    x = w - lw - margin if corner.endswith("right") else margin
    y = margin if corner.startswith("top") else h - lh - margin
    return max(x, 0), max(y, 0)


def composite_linear(image: np.ndarray, legend: Legend, corner: str = "top_right", margin: int = 12) -> np.ndarray:
    """``image`` (height, width, 3|4) linear, row 0 at the top, with the legend laid over it
    (its sRGB colours linearised, so an sRGB-encoded copy shows them as drawn)."""
    out = np.array(image, dtype=np.float32, copy=True)
    h, w = out.shape[:2]
    x, y = placement((w, h), legend.size, corner, margin)
    part = legend.rgba[: h - y, : w - x]
    ph, pw = part.shape[:2]
    alpha = part[..., 3:4]
    region = out[y : y + ph, x : x + pw]
    region[..., :3] = srgb_to_linear(part[..., :3]) * alpha + region[..., :3] * (1.0 - alpha)
    if out.shape[2] == 4:
        region[..., 3:4] = alpha + region[..., 3:4] * (1.0 - alpha)
    return out
