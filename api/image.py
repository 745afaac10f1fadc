"""An image a verb returns: linear float pixels, said so, shown by Jupyter."""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.color_space import linear_to_srgb

LINEAR = "linear Rec.709 (scene-referred, as the EXR holds it)"


@dataclass(frozen=True)
class Image:
    """``pixels``: (height, width, 4) float32, linear Rec.709 RGB and alpha, row 0 at the
    top: the values an EXR of the command line holds (the preview's premultiplied by its
    alpha; a render's alpha 1). ``display()`` is what its PNG shows: sRGB, 8-bit.
    ``info``: what made it (the engine, the timings, the texture, ...)."""

    pixels: np.ndarray
    info: dict = field(default_factory=dict, compare=False)
    color_space: str = LINEAR

    def __post_init__(self):
        data = np.asarray(self.pixels, dtype=np.float32)
        if data.ndim != 3 or data.shape[2] not in (3, 4):
            raise ValueError(f"an image is (height, width, 3 or 4), got {data.shape}")
        if data.shape[2] == 3:
            data = np.concatenate([data, np.ones((*data.shape[:2], 1), np.float32)], axis=2)
        object.__setattr__(self, "pixels", data)

    @property
    def width(self) -> int:
        return int(self.pixels.shape[1])

    @property
    def height(self) -> int:
        return int(self.pixels.shape[0])

    @property
    def rgb(self) -> np.ndarray:
        return self.pixels[..., :3]

    @property
    def alpha(self) -> np.ndarray:
        return self.pixels[..., 3]

    def __array__(self, dtype=None, copy=None):
        return self.pixels if dtype is None else self.pixels.astype(dtype)

    def display(self) -> np.ndarray:
        """(height, width, 3) uint8: the sRGB (display-referred) values of its PNG."""
        return np.round(np.clip(linear_to_srgb(np.clip(self.rgb, 0.0, 1.0)), 0.0, 1.0) * 255.0).astype(np.uint8)

    def save(self, path) -> Path:
        """Write it as the command line does: .png (sRGB, 8-bit) or .exr (linear float)."""
        from . import session

        return Path(session.call("addon.bridge.image_files", "save_image", str(path), self.pixels))

    def _repr_png_(self) -> bytes:
        from PIL import Image as PILImage

        buffer = io.BytesIO()
        PILImage.fromarray(self.display()).save(buffer, format="PNG")
        return buffer.getvalue()

    def __repr__(self) -> str:
        what = self.info.get("engine", "image")
        return f"<volviz.Image {self.width}x{self.height} {what}, {self.color_space}>"
