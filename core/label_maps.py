"""Label maps (segmentations): integer IDs per voxel, each label a colour, shown or hidden.

A label map is never interpolated between IDs: the preview reads its voxels
nearest-neighbour (``texelFetch``) and looks each ID up in a table of ``MAX_LABEL + 1`` at
most (colour and extinction; 0 for label 0, the background, and for hidden labels). The
composite blends the 8 looked-up voxels around a sample trilinearly (extinction, and
extinction x colour), which is each label's mask interpolated: what Cycles and EEVEE read
from the VDB's mask grids and what the reference ``volviz_ea`` computes. The table is what
``LabelTable.lut`` returns; the GPU side treats it as the transfer function of the volume.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import VolVizError

# The largest label ID the preview's table holds (a 1D texture of MAX_LABEL + 1 texels;
# FreeSurfer's largest, 14175, fits).
MAX_LABEL = 16383
# NIfTI's intent code for label maps (NIFTI_INTENT_LABEL).
NIFTI_INTENT_LABEL = 1002
# Categorical colours (Matplotlib's tab20, in its order), cycled by label index.
PALETTE = (
    (0.122, 0.467, 0.706), (0.682, 0.780, 0.910), (1.000, 0.498, 0.055), (1.000, 0.733, 0.471),
    (0.173, 0.627, 0.173), (0.596, 0.875, 0.541), (0.839, 0.153, 0.157), (1.000, 0.596, 0.588),
    (0.580, 0.404, 0.741), (0.773, 0.690, 0.835), (0.549, 0.337, 0.294), (0.769, 0.612, 0.580),
    (0.890, 0.467, 0.761), (0.969, 0.714, 0.824), (0.498, 0.498, 0.498), (0.780, 0.780, 0.780),
    (0.737, 0.741, 0.133), (0.859, 0.859, 0.553), (0.090, 0.745, 0.812), (0.620, 0.855, 0.898),
)  # fmt: skip


def label_ids(data: np.ndarray, path=None, element: str = "labels") -> tuple[int, ...]:
    """The labels present (sorted, 0 left out), checked to be IDs: integers in 0..MAX_LABEL."""
    values = np.unique(np.asarray(data))
    if values.size and (values.min() < 0 or values.max() > MAX_LABEL):
        raise VolVizError(
            f"label IDs must be 0..{MAX_LABEL}, the map holds {values.min():g}..{values.max():g}",
            path=path,
            element=element,
        )
    fractional = values[values != np.round(values)]
    if fractional.size:
        raise VolVizError(
            f"a label map holds integer IDs; it holds {fractional[0]:g} (is this an intensity image?)",
            path=path,
            element=element,
        )
    return tuple(int(v) for v in values if v != 0)


# Final renders read one mask grid per label (1 inside, 0 outside, interpolated: smooth
# boundaries, never another ID between two); the VDB holds them for the first this many labels.
MAX_RENDER_LABELS = 64


def mask_grid_name(field_name: str, label: int) -> str:
    """The name of label ``label``'s mask grid beside the ID grid ``field_name``."""
    return f"{field_name}__label_{label}"


def label_masks(volume) -> list:
    """The mask Volumes of a label map's first MAX_RENDER_LABELS labels (the VDB's extra grids)."""
    from dataclasses import replace

    ids = label_ids(volume.data, element=volume.field_name)[:MAX_RENDER_LABELS]
    return [
        replace(
            volume,
            data=(volume.data == k).astype(np.float32),
            field_name=mask_grid_name(volume.field_name, k),
            units="",
            labels=False,
        )
        for k in ids
    ]


def palette_color(index: int) -> tuple[float, float, float]:
    return PALETTE[index % len(PALETTE)]


@dataclass(frozen=True)
class LabelTable:
    """labels : ((id, (r, g, b), visible), ...); extinction : per metre of a visible label.

    Stands in for the TransferFunction of a label volume on the GPU side: ``lut`` is its
    table (RGB colour, extinction in A) indexed by ID, ``classify`` the same on the CPU."""

    labels: tuple
    extinction: float = 10.0
    log_scale: bool = False

    def __post_init__(self):
        labels = tuple((int(i), tuple(float(c) for c in rgb), bool(v)) for i, rgb, v in self.labels)
        if any(not 0 < i <= MAX_LABEL for i, _, _ in labels):
            raise VolVizError(f"label IDs must be 1..{MAX_LABEL}", element="labels")
        if not (np.isfinite(self.extinction) and self.extinction >= 0):
            raise VolVizError("label extinction must be finite and >= 0", element="labels")
        object.__setattr__(self, "labels", labels)

    @property
    def size(self) -> int:
        """Texels of the table: one per ID up to the largest."""
        return 1 + max((i for i, _, _ in self.labels), default=0)

    @property
    def normalisation(self) -> tuple[float, float]:
        return (0.0, 1.0)  # IDs are looked up as they are

    @property
    def max_extinction(self) -> float:
        return self.extinction

    @property
    def value_range(self) -> tuple[float, float]:
        return (0.0, float(self.size - 1))

    def lut(self, size: int | None = None) -> np.ndarray:
        """(size, 4) float32: colour and extinction of each ID (0 for the background and hidden)."""
        table = np.zeros((self.size if size is None else size, 4), np.float32)
        for label, rgb, visible in self.labels:
            if label < len(table):
                table[label, :3] = rgb
                table[label, 3] = self.extinction if visible else 0.0
        return table

    def classify(self, values) -> tuple[np.ndarray, np.ndarray]:
        """(colour (..., 3), extinction (...)) of the nearest ID of each value."""
        table = self.lut()
        index = np.clip(np.rint(np.asarray(values, dtype=np.float64)), 0, len(table) - 1).astype(np.int64)
        return table[index, :3].astype(np.float64), table[index, 3].astype(np.float64)
