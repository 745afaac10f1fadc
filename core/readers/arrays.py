"""A reader's array to a Volume: converted to float32 in x-fastest index order, non-finite
values refused or masked, slices stacked, microscope channels split with their colours."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import VolVizError
from ..volume import Volume, first_nonfinite_index
from .input_checks import check_dtype
from .placement import Placement

# Largest magnitude a float32 holds; larger finite input would become Inf.
FLOAT32_MAX = float(np.finfo(np.float32).max)


NONFINITE_POLICIES = ("refuse", "mask")


def slices_to_volume_order(stack: np.ndarray) -> np.ndarray:
    """(nz, ny, nx) pages of rows of columns to [i, j, k] = x, y, z with row 0 at the top (j = ny - 1)."""
    return stack.transpose(2, 1, 0)[:, ::-1, :]


def channel_volumes(
    stack, names, placement: Placement, file_affine, unit: str, *, path, colors=None, **volume_options
) -> list:
    """One placed Volume per channel of a (c, nz, ny, nx) stack (a microscope's pages of rows),
    named by ``names``; a single channel is a field of its own (channel -1). ``colors``: each
    channel's display colour (linear RGB 0..1, or None) where the file gives them; a single
    channel keeps none (its TF is the preset's, as any field's)."""
    channels = len(stack)
    colors = list(colors or []) + [None] * channels
    return [
        placed_volume(
            slices_to_volume_order(stack[c]),
            placement,
            file_affine,
            unit,
            path=path,
            field_name=names[c],
            channel=c if channels > 1 else -1,
            channel_color=colors[c] if channels > 1 else None,
            **volume_options,
        )
        for c in range(channels)
    ]


def srgb_channel_color(rgb) -> tuple[float, float, float] | None:
    """A channel's display colour as a file gives it, 8-bit sRGB (R, G, B in 0..255), as the
    linear RGB in 0..1 that ``Volume.channel_color`` holds; None for white, which says no
    colour (OME's default Color -1, ImageJ's Grays LUT): such a channel's TF is the preset's."""
    from ..color_space import srgb_to_linear

    rgb = np.asarray(rgb, dtype=np.float64)
    if np.all(rgb >= 255.0):
        return None
    return tuple(float(c) for c in srgb_to_linear(rgb / 255.0))


def to_volume(
    array,
    affine,
    *,
    path,
    field_name: str,
    nonfinite: str = "refuse",
    units: str = "",
    length_unit: str = "",
    world_scale: float = 1.0,
    time_step: int = 0,
    time_steps: int = 1,
    labels: bool = False,
    channel: int = -1,
    channel_color=None,
    placement_note: str = "",
) -> Volume:
    """A float32 Volume from any numeric array of shape (nx, ny, nz) (step ``time_step`` of
    the ``time_steps`` a 4D file holds).

    nonfinite : 'refuse' raises on the first NaN/Inf, naming its voxel;
    'mask' sets them to 0 and leaves them out of ``Volume.active`` (the
    count is ``Volume.masked_voxels``).
    """
    if nonfinite not in NONFINITE_POLICIES:
        raise VolVizError(f"nonfinite must be one of {NONFINITE_POLICIES}, got {nonfinite!r}", path=path)
    array = np.asarray(array)
    source_dtype = array.dtype
    check_dtype(array.dtype, path, field_name)
    if array.ndim != 3:
        raise VolVizError(f"expected a 3D array, got shape {array.shape}", path=path, element=field_name)
    active = None
    if array.dtype.kind == "f":
        finite = np.isfinite(array)
        if not finite.all():
            if nonfinite == "refuse":
                bad = first_nonfinite_index(array)
                raise VolVizError(
                    f"value {array[bad]} at voxel {bad} is not finite (use nonfinite='mask' to "
                    f"mask the {int((~finite).sum())} such voxels)",
                    path=path,
                    element=field_name,
                )
            array = np.where(finite, array, 0)
            active = finite
        # Only types wider than float32 can hold values beyond its range (float16 cannot).
        too_big = (
            np.abs(np.where(np.isfinite(array), array, 0)) > FLOAT32_MAX
            if array.dtype.itemsize > 4
            else np.zeros(array.shape, dtype=bool)
        )
        if too_big.any():
            where = tuple(int(v) for v in np.argwhere(too_big)[0])
            raise VolVizError(
                f"value {array[where]} at voxel {where} exceeds float32 range", path=path, element=field_name
            )
    try:
        return Volume(
            np.asarray(array, dtype=np.float32),
            affine,
            field_name=field_name,
            units=units,
            active=active,
            source_dtype=str(source_dtype),
            length_unit=length_unit,
            world_scale=world_scale,
            time_step=time_step,
            time_steps=time_steps,
            labels=labels,
            channel=channel,
            channel_color=None if channel_color is None else tuple(float(c) for c in channel_color),
            placement_note=placement_note,
        )
    except VolVizError as err:
        raise VolVizError(err.reason, path=path, element=field_name) from None


def placement_options(placement: Placement, file_affine, unit: str, path) -> dict:
    """What ``to_volume`` and ``vector_volume`` take to place a volume by ``placement`` from
    the file's own affine (None: none) in its length ``unit``: the affine in metres, and the
    unit and factor it was read with."""
    return {
        "affine": placement.affine(file_affine, unit, path),
        "length_unit": unit,
        "world_scale": placement.world_scale(unit, path),
    }


def placed_volume(array, placement: Placement, file_affine, unit: str, *, path, **volume_options) -> Volume:
    """``to_volume`` placed by ``placement`` (``placement_options``)."""
    return to_volume(array, path=path, **placement_options(placement, file_affine, unit, path), **volume_options)


def vector_volume(components, affine, *, path, field_name: str, nonfinite: str = "refuse", **volume_options) -> Volume:
    """The magnitude of a (nx, ny, nz, 3) vector array as a Volume named ``NAME_magnitude``
    that carries the vector (``Volume.vector``, named ``field_name``). A voxel with a NaN/Inf
    component is refused, or masked (0, its vector 0) as ``to_volume`` masks."""
    components = np.asarray(components)
    check_dtype(components.dtype, path, field_name)
    if components.ndim != 4 or components.shape[3] != 3:
        raise VolVizError(
            f"expected (nx, ny, nz, 3) vectors, got shape {components.shape}", path=path, element=field_name
        )
    squares = np.zeros(components.shape[:3])
    finite = np.ones(components.shape[:3], dtype=bool)
    for c in range(3):
        part = components[..., c].astype(np.float64)
        if components.dtype.kind == "f":
            finite &= np.isfinite(part)
        squares += np.where(np.isfinite(part), part, 0.0) ** 2
    magnitude = np.sqrt(squares)
    if not finite.all():
        magnitude[~finite] = np.nan  # to_volume refuses or masks it, naming the voxel
    volume = to_volume(magnitude, affine, path=path, field_name=f"{field_name}_magnitude", nonfinite=nonfinite,
                       **volume_options)  # fmt: skip
    vector = np.where(finite[..., None], components, 0).astype(np.float32)
    if not np.all(np.isfinite(vector)):
        raise VolVizError("a vector component exceeds float32 range", path=path, element=field_name)
    return dataclasses.replace(volume, vector=vector, vector_name=field_name, source_dtype=str(components.dtype))


def placed_vector_volume(components, placement: Placement, file_affine, unit: str, *, path, **volume_options) -> Volume:
    """``vector_volume`` placed as ``placed_volume`` places."""
    return vector_volume(
        components, path=path, **placement_options(placement, file_affine, unit, path), **volume_options
    )
