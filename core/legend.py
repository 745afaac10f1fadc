"""Legends: a colour bar of a transfer function with value ticks, its field's name and
units, and a scale bar in world units, drawn as one RGBA image.

The same image is drawn in the viewport (``addon.ui.legend_overlay``) and composited into
rendered stills and animation frames (``composite_linear``), so the two show the same
legend. Pixels are display (sRGB) colours with straight alpha: the bar at value v shows
the TF's colour at v as an sRGB image shows it (``linear_to_srgb(tf.color_at(u))``).

The bar runs upwards from Min (bottom) to Max (top): bar row r (0 at the bar's top)
shows u = 1 - (r + 1/2) / L for a bar L rows long, and a tick at value v sits at
y = top + (1 - u(v)) L (pixel edges; row centres at + 1/2), u(v) as the TF normalises
(linear or log10). Text is drawn with Pillow's bundled FreeType font.

Legends fit the image they are laid over (``lay_out``): their sizes are given for an image
REFERENCE_HEIGHT pixels tall and scale with the image's height (not under readable
floors); the colour bars (one per channel of a microscopy file) stack in their corner's
column and the scale bar sits at the column's other end, a gap apart, shrunk to fit where
the image is small, the scale bar left out (with a note) as a last resort. Every legend
then lies wholly in the image, none over another.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import lru_cache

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
    title : the text above a colour bar ("" for none, and for a scale bar).
    font_size : the text's height in pixels.
    """

    rgba: np.ndarray
    bar: tuple[int, int, int, int]
    ticks: tuple[tuple[float, str, float], ...]
    title: str = ""
    font_size: int = 13

    @property
    def size(self) -> tuple[int, int]:
        return self.rgba.shape[1], self.rgba.shape[0]


@lru_cache(maxsize=64)
def _font(size: int):
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def _text_width(text: str, font_size: int) -> int:
    return _font(font_size).getbbox(text)[2] if text else 0


def _pad(font_size: int) -> int:
    """The space around a legend's contents (and between its title and its bar)."""
    return max(4, font_size // 2)


def _tick_mark(font_size: int) -> int:
    """A tick mark's length in pixels (its width: one pixel in 13 of text height)."""
    return max(4, font_size // 3)


def _bar_rows(font_size: int, titled: bool) -> tuple[int, int]:
    """(rows above a colour bar's bar, rows below it) in its image: the padding, the title and
    half a label's height at each end, where the end ticks' labels reach."""
    pad = _pad(font_size)
    return pad + (font_size + pad if titled else 0) + font_size // 2, font_size // 2 + pad


# Neighbouring tick labels sit at least this many text heights apart (fewer ticks on a
# short bar, so that labels do not run into each other).
TICK_SPACING = 1.2


def _ticks_for(tf: TransferFunction, length: int, font_size: int) -> tuple[float, ...]:
    """``ticks_of`` the TF, about 6 of them, fewer where ``length`` pixels leave neighbouring
    labels closer than TICK_SPACING text heights."""
    for target in range(6, 2, -1):
        ticks = ticks_of(tf, target)
        rows = np.sort([(1.0 - float(tf.normalise(v))) * length for v in ticks])
        if len(ticks) < 3 or np.diff(rows).min() >= TICK_SPACING * font_size:
            return ticks
    return ticks


def _shortened(title: str, font_size: int, room: int) -> str:
    """``title``, cut short with "..." where it is wider than ``room`` pixels."""
    if _text_width(title, font_size) <= room:
        return title
    for end in range(len(title) - 1, 0, -1):
        cut = title[:end].rstrip() + "..."
        if _text_width(cut, font_size) <= room:
            return cut
    return ""


@dataclass(frozen=True)
class _BarLayout:
    """Where a colour bar's parts go in its image (``color_bar`` draws them there)."""

    ticks: tuple[float, ...]
    labels: tuple[str, ...]
    title: str
    pad: int
    top: int
    width: int
    height: int


def _bar_layout(tf, title: str, length: int, thickness: int, font_size: int, max_width: int | None) -> _BarLayout:
    ticks = _ticks_for(tf, length, font_size)
    labels = tuple(tick_label(v, ticks, tf.log_scale) for v in ticks)
    pad = _pad(font_size)
    label_w = max((_text_width(s, font_size) for s in labels), default=0)
    bar_w = pad + thickness + _tick_mark(font_size) + 3 + label_w + pad
    if title and max_width is not None:
        title = _shortened(title, font_size, max(max_width, bar_w) - 2 * pad)
    above, below = _bar_rows(font_size, bool(title))
    width = max(bar_w, _text_width(title, font_size) + 2 * pad)
    return _BarLayout(ticks, labels, title, pad, above, width, above + length + below)


def color_bar(
    tf: TransferFunction,
    title: str = "",
    length: int = 200,
    thickness: int = 16,
    font_size: int = 13,
    max_width: int | None = None,
) -> Legend:
    """A vertical colour bar ``length`` pixels long with ticks, labels and a title (cut short
    with "..." where it would make the image wider than ``max_width`` pixels)."""
    from PIL import Image, ImageDraw

    if length < 16 or thickness < 2 or font_size < 4:
        raise VolVizError(
            f"a colour bar needs length >= 16, thickness >= 2, font size >= 4 px, got {length}, {thickness}, "
            f"{font_size}",
            element="legend",
        )
    font = _font(font_size)
    parts = _bar_layout(tf, title, length, thickness, font_size, max_width)
    x0, top = parts.pad, parts.top
    image = Image.new("RGBA", (parts.width, parts.height), tuple(int(round(c * 255)) for c in BACKGROUND))
    draw = ImageDraw.Draw(image)
    text = tuple(int(c * 255) for c in TEXT)
    if parts.title:
        draw.text((parts.pad, parts.pad), parts.title, font=font, fill=text)
    placed = []
    for value, label in zip(parts.ticks, parts.labels, strict=True):
        y = top + (1.0 - float(tf.normalise(value))) * length
        row = min(int(math.floor(y)), top + length - 1)
        mark = _tick_mark(font_size)
        draw.line([(x0 + thickness, row), (x0 + thickness + mark, row)], fill=text, width=max(1, font_size // 13))
        box = font.getbbox(label)
        draw.text((x0 + thickness + mark + 3, y - (box[1] + box[3]) / 2.0), label, font=font, fill=text)
        placed.append((float(value), label, float(y)))
    rgba = np.asarray(image, dtype=np.float32) / 255.0
    u = 1.0 - (np.arange(length) + 0.5) / length
    rgba[top : top + length, x0 : x0 + thickness, :3] = linear_to_srgb(tf.color_at(u))[:, None, :]
    rgba[top : top + length, x0 : x0 + thickness, 3] = 1.0
    return Legend(rgba, (x0, top, x0 + thickness, top + length), tuple(placed), parts.title, font_size)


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


def file_units_per_pixel(camera, point, magnification: float = 1.0) -> float:
    """The file's length (metres; in the volume's world unit where that is not metres,
    ``scale_bar_unit``) one pixel of ``camera`` spans at the world ``point`` (a
    volume's centre): ``world_per_pixel`` at its view depth, the volume's ``magnification``
    divided out (a microscope's micrometres placed as millimetres: ``Volume.magnification``),
    so that a scale bar shows the file's true lengths. The scale bar of the viewport, of
    renders and of ``volviz preview``."""
    return world_per_pixel(camera, view_depth(camera.camera_to_world, point)) / magnification


def scale_bar_unit(world_unit: str = "") -> str:
    """The unit a volume's scale bar is labelled in: its world unit where its world coordinates
    are not metres (``Volume.world_unit``: particles kept in their file's Mpc say "10 Mpc", not
    "10 m"), else metres (with SI prefixes below a centimetre, ``length_label``)."""
    return str(world_unit).strip() or "m"


# SI prefixes for lengths under a centimetre (a microscope's micrometres, a cryo-EM map's
# nanometres), largest first; longer ones are shown in metres as they are. Micrometres are
# "um": Pillow's default font (the legends') has no glyph for the micro sign.
METRE_PREFIXES = ((1e-3, "mm"), (1e-6, "um"), (1e-9, "nm"), (1e-12, "pm"))


def length_label(length: float, unit: str = "m") -> str:
    """A scale bar's text: in metres with an SI prefix below 1 cm ("500 nm", "2 um"),
    otherwise the length as a tick label with its unit (any other unit as it is: "10 Mpc")."""
    if unit == "m" and 0 < length < 1e-2:
        factor, name = next(((f, n) for f, n in METRE_PREFIXES if length >= f * (1 - 1e-9)), METRE_PREFIXES[-1])
        return f"{length / factor:.3g} {name}"
    return f"{tick_label(length, [length])} {unit}".strip()


def _rule(font_size: int) -> int:
    """A scale bar's thickness, and the space between it and its label, in pixels."""
    return max(4, font_size // 3)


def _scale_bar_height(font_size: int) -> int:
    return 2 * _pad(font_size) + font_size + 2 * _rule(font_size)


def _scale_length(units_per_pixel: float, target_px: float) -> tuple[float, float]:
    """(the longest 1-2-5 world length up to ``target_px`` pixels, its pixels)."""
    if not (np.isfinite(units_per_pixel) and units_per_pixel > 0):
        raise VolVizError(
            f"a scale bar needs a finite world size per pixel > 0, got {units_per_pixel}", element="legend"
        )
    wanted = target_px * units_per_pixel
    exponent = math.floor(math.log10(wanted))
    mantissa = wanted / 10.0**exponent
    length = (5.0 if mantissa >= 5.0 else 2.0 if mantissa >= 2.0 else 1.0) * 10.0**exponent  # 1-2-5, not longer
    return length, length / units_per_pixel


def _scale_bar_width(units_per_pixel: float, unit: str, target_px: int, font_size: int) -> int:
    length, px = _scale_length(units_per_pixel, target_px)
    return max(max(int(round(px)), 1), _text_width(length_label(length, unit), font_size)) + 2 * _pad(font_size)


def scale_bar(units_per_pixel: float, unit: str = "m", target_px: int = 120, font_size: int = 13) -> Legend:
    """A bar of the longest 1-2-5 world length up to ``target_px`` pixels, labelled
    (``ticks`` holds (length, label, its width in pixels))."""
    from PIL import Image, ImageDraw

    length, px = _scale_length(units_per_pixel, target_px)
    label = length_label(length, unit)
    font = _font(font_size)
    pad, rule = _pad(font_size), _rule(font_size)
    bar_px = max(int(round(px)), 1)
    width = _scale_bar_width(units_per_pixel, unit, target_px, font_size)
    image = Image.new("RGBA", (width, _scale_bar_height(font_size)), tuple(int(round(c * 255)) for c in BACKGROUND))
    draw = ImageDraw.Draw(image)
    draw.text((pad, pad), label, font=font, fill=tuple(int(c * 255) for c in TEXT))
    y = pad + font_size + rule
    draw.rectangle([pad, y, pad + bar_px - 1, y + rule - 1], fill=tuple(int(c * 255) for c in TEXT))
    rgba = np.asarray(image, dtype=np.float32) / 255.0
    return Legend(rgba, (pad, y, pad + bar_px, y + rule), ((length, label, px),), "", font_size)


# -- placing it --------------------------------------------------------------------------------


def placement(image_size, legend_size, corner: str, margin: int = 12) -> tuple[int, int]:
    """(x, y) of the legend's top-left pixel in an image (row 0 at the top)."""
    if corner not in CORNERS:
        raise VolVizError(f"unknown corner {corner!r} (known: {', '.join(CORNERS)})", element="legend")
    (w, h), (lw, lh) = image_size, legend_size
    x = w - lw - margin if corner.endswith("right") else margin
    y = margin if corner.startswith("top") else h - lh - margin
    return max(x, 0), max(y, 0)


def _lay_over(out: np.ndarray, legend: Legend, x: int, y: int) -> None:
    """Lay ``legend`` over ``out`` (linear, in place) with its top-left pixel at (x, y); what
    lies beyond the image's edges is cut."""
    h, w = out.shape[:2]
    x0, y0 = max(x, 0), max(y, 0)
    part = legend.rgba[y0 - y : h - y, x0 - x : w - x]
    ph, pw = part.shape[:2]
    if ph <= 0 or pw <= 0:
        return
    alpha = part[..., 3:4]
    region = out[y0 : y0 + ph, x0 : x0 + pw]
    region[..., :3] = srgb_to_linear(part[..., :3]) * alpha + region[..., :3] * (1.0 - alpha)
    if out.shape[2] == 4:
        region[..., 3:4] = alpha + region[..., 3:4] * (1.0 - alpha)


def composite_linear(image: np.ndarray, legend: Legend, corner: str = "top_right", margin: int = 12) -> np.ndarray:
    """``image`` (height, width, 3|4) linear, row 0 at the top, with the legend laid over it
    (its sRGB colours linearised, so an sRGB-encoded copy shows them as drawn)."""
    out = np.array(image, dtype=np.float32, copy=True)
    h, w = out.shape[:2]
    _lay_over(out, legend, *placement((w, h), legend.size, corner, margin))
    return out


def composite_placed(image: np.ndarray, placed) -> np.ndarray:
    """``image`` (height, width, 3|4) linear, row 0 at the top, with legends laid over it:
    ``placed`` is ((Legend, (x, y)), ...) (a ``LegendLayout``), (x, y) each one's top-left pixel."""
    out = np.array(image, dtype=np.float32, copy=True)
    for legend, (x, y) in placed:
        _lay_over(out, legend, int(x), int(y))
    return out


# -- fitting legends to an image ---------------------------------------------------------------

# The legend's sizes (a colour bar's length, width and font, the margin to the image's edge)
# are those of an image this tall, the preview's default 512 x 512; other images scale them
# with their height, not under the floors below.
REFERENCE_HEIGHT = 512
MARGIN = 12
GAP = 8  # between legends stacked in one column
# The least a legend's sizes are scaled to (px): text still readable, a bar still a bar.
FONT_FLOOR = 9
LENGTH_FLOOR = 48
THICKNESS_FLOOR = 6
MARGIN_FLOOR = 4
GAP_FLOOR = 4
# Where the image has no room for the legends at those sizes, they shrink to these before
# the scale bar is left out (and then the colour bars, last first).
FONT_LEAST = 7
LENGTH_LEAST = 16
# A scale bar's longest length: this many pixels at the reference height and below (while
# the image is wide enough), more on taller images.
SCALE_BAR_PX = 120
SCALE_BAR_LEAST_PX = 16


@dataclass(frozen=True)
class ColorBarSpec:
    """A colour bar to lay out: its transfer function and title."""

    tf: TransferFunction
    title: str = ""


@dataclass(frozen=True)
class LegendLayout:
    """Legends laid out in an image of ``image_size`` (width, height) pixels.

    placed : ((Legend, (x, y)), ...), the colour bars (top to bottom) then the scale bar, (x, y)
    each one's top-left pixel (row 0 at the top); each lies wholly in the image, none over another.
    notes : what was left out for want of room, as sentences for the caller to report.

    Iterating gives ``placed``.
    """

    image_size: tuple[int, int]
    placed: tuple[tuple[Legend, tuple[int, int]], ...] = ()
    notes: tuple[str, ...] = ()

    def __iter__(self):
        return iter(self.placed)

    def __len__(self) -> int:
        return len(self.placed)


def _scaled(value: int, scale: float, floor: int) -> int:
    """``value`` pixels (at REFERENCE_HEIGHT) at ``scale`` times that height, not under
    ``floor`` (nor above ``value`` where ``value`` itself is under it)."""
    return max(min(value, floor), round(value * scale))


# The viewport redraws often with nothing changed: each legend image is drawn (with Pillow)
# once for its inputs (a TF is a frozen, hashable dataclass), not at every redraw.
@lru_cache(maxsize=32)
def _drawn_color_bar(tf, title, length, thickness, font_size, max_width) -> Legend:
    legend = color_bar(tf, title, length, thickness, font_size, max_width)
    legend.rgba.setflags(write=False)  # shared by every caller of the cache
    return legend


@lru_cache(maxsize=32)
def _drawn_scale_bar(units_per_pixel, unit, target_px, font_size) -> Legend:
    legend = scale_bar(units_per_pixel, unit, target_px, font_size)
    legend.rgba.setflags(write=False)
    return legend


def lay_out(
    image_size,
    color_bars=(),
    units_per_pixel: float | None = None,
    corner: str = "top_right",
    *,
    length: int = 200,
    thickness: int = 16,
    font_size: int = 13,
    unit: str = "m",
) -> LegendLayout:
    """The legends over an image of ``image_size`` (width, height) pixels: a colour bar for each
    of ``color_bars`` (``ColorBarSpec``s) in ``corner``, stacked downwards a gap apart, and
    a scale bar of ``units_per_pixel`` (None: none) at the other end of that column
    (``OPPOSITE_CORNER``).

    length, thickness, font_size : the colour bars' (and the scale bar's text) at an image
    REFERENCE_HEIGHT pixels tall; scaled with the image's height, not under the floors.
    Where the column has no room for them, the bars get shorter (to LENGTH_FLOOR), then the
    text smaller (to FONT_LEAST, the bars then to LENGTH_LEAST); where even that does not fit,
    the scale bar is left out, then colour bars from the last, each with a note. A title too
    wide for the image is cut short.
    """
    if corner not in CORNERS:
        raise VolVizError(f"unknown corner {corner!r} (known: {', '.join(CORNERS)})", element="legend")
    w, h = (int(v) for v in image_size)
    scale = h / REFERENCE_HEIGHT
    margin, gap = _scaled(MARGIN, scale, MARGIN_FLOOR), _scaled(GAP, scale, GAP_FLOOR)
    length0, font0 = _scaled(length, scale, LENGTH_FLOOR), _scaled(font_size, scale, FONT_FLOOR)
    thick = _scaled(thickness, scale, THICKNESS_FLOOR)
    room_w, room_h = w - 2 * margin, h - 2 * margin
    target0 = max(SCALE_BAR_PX, round(SCALE_BAR_PX * scale))

    def scale_target(font: int) -> int:
        return min(target0, room_w - 2 * _pad(font))

    def fitting(bars, with_scale: bool, font: int, least: int) -> int | None:
        """The bars' length that fits the column at ``font`` (None: none of ``least`` or more)."""
        rows = sum(sum(_bar_rows(font, bool(b.title))) for b in bars) + gap * max(len(bars) - 1, 0)
        if with_scale:
            if scale_target(font) < SCALE_BAR_LEAST_PX:
                return None
            if _scale_bar_width(units_per_pixel, unit, scale_target(font), font) > room_w:
                return None
            rows += _scale_bar_height(font) + (gap if bars else 0)
        bar_length = min(length0, (room_h - rows) // len(bars)) if bars else length0
        if (bars and bar_length < least) or rows > room_h:
            return None
        widths = (_bar_layout(b.tf, b.title, bar_length, thick, font, room_w).width for b in bars)
        return bar_length if all(width <= room_w for width in widths) else None

    def fit(bars, with_scale: bool) -> tuple[int, int] | None:
        """(bar length, font size) of the largest text that fits, the bars as long as they may be."""
        for font in range(font0, min(FONT_LEAST, font0) - 1, -1):
            least = min(length0, LENGTH_FLOOR if font > FONT_LEAST else LENGTH_LEAST)
            bar_length = fitting(bars, with_scale, font, least)
            if bar_length is not None:
                return bar_length, font
        return None

    bars, with_scale, notes = list(color_bars), units_per_pixel is not None, []
    sizes = fit(bars, with_scale)
    if sizes is None and with_scale:
        with_scale = False
        notes.append(f"the scale bar is left out: a {w} x {h} image has no room for it")
        sizes = fit(bars, False) if bars else None
    while sizes is None and bars:
        left = bars.pop()
        notes.append(f"the colour bar {left.title!r} is left out: a {w} x {h} image has no room for it")
        sizes = fit(bars, False) if bars else None
    if sizes is None:
        return LegendLayout((w, h), (), tuple(notes))
    bar_length, font = sizes

    right, top = corner.endswith("right"), corner.startswith("top")
    drawn = [_drawn_color_bar(b.tf, b.title, bar_length, thick, font, room_w) for b in bars]
    column = sum(d.size[1] for d in drawn) + gap * max(len(drawn) - 1, 0)
    y = margin if top else h - margin - column
    placed = []
    for legend in drawn:
        placed.append((legend, (w - margin - legend.size[0] if right else margin, y)))
        y += legend.size[1] + gap
    if with_scale:
        legend = _drawn_scale_bar(float(units_per_pixel), unit, scale_target(font), font)
        lw, lh = legend.size
        below = OPPOSITE_CORNER[corner].startswith("bottom")  # the column's other end
        placed.append((legend, (w - margin - lw if right else margin, h - margin - lh if below else margin)))
    return LegendLayout((w, h), tuple(placed), tuple(notes))


def channel_titles(names) -> list[str]:
    """Titles for the colour bars of a file's channels, from their objects' names: the names
    less the words they all begin with ("cells cells_DAPI", "cells cells_GFP": "DAPI",
    "GFP"); the names as they are where they share no whole word."""
    names = list(names)
    if len(names) < 2:
        return names
    shared = os.path.commonprefix(names)
    cut = max(shared.rfind(sep) for sep in " _-.") + 1
    return names if cut == 0 or any(len(n) <= cut for n in names) else [n[cut:] for n in names]
