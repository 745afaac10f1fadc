"""Choose the finest resolution level of a volume that this GPU can hold."""

from __future__ import annotations

from ..core.errors import VolVizError
from ..core.multiresolution import fit, fit_compact
from ..core.texture_precision import PRECISIONS
from ..core.volume import Volume

# Largest float32 volume texture the preview uploads (bytes); beyond it, or
# beyond the GPU's 3D texture size, the preview shows a coarser level.
PREVIEW_MEMORY_BUDGET = 1 << 30
# Blender's gpu module reports only the 2D limit; OpenGL 4 guarantees 3D
# textures of 2048 per axis (Mesa llvmpipe and most GPUs stop there).
MAX_3D_TEXTURE_SIZE = 2048


def texture_limit() -> int:
    """The largest 3D texture side this GPU takes (call on the thread that owns the GPU)."""
    import gpu

    return min(gpu.capabilities.max_texture_size_get(), MAX_3D_TEXTURE_SIZE)


def check_gpu_grid(shape, element: str = "grid") -> None:
    """Refuse a resampling grid that the GPU passes cannot hold as one 3D image (before any
    texture is made: the driver's own failure says only "unknown error")."""
    limit = texture_limit()
    if max(int(n) for n in shape) > limit:
        raise VolVizError(
            f"{tuple(int(n) for n in shape)} is wider than the GPU's largest 3D texture ({limit} a side): "
            "resample at a coarser resolution, or on the CPU (--backend cpu)",
            element=element,
        )


def fit_to_gpu(
    volume: Volume, budget_bytes: int = PREVIEW_MEMORY_BUDGET, limit: int | None = None
) -> tuple[Volume, int]:
    """(volume to upload, level): level 0 is full resolution, each level halves it.
    ``limit``: the texture limit read beforehand (``texture_limit``), for worker threads."""
    return fit(volume, texture_limit() if limit is None else limit, budget_bytes)


def fit_with_precision(
    volume: Volume, request: str = "auto", budget_bytes: int = PREVIEW_MEMORY_BUDGET, limit: int | None = None
) -> tuple[Volume, int, str]:
    """(volume, level, precision): ``request`` "auto" keeps float32 while it fits and takes
    16 bits a voxel before halving the resolution (``core.multiresolution.fit_compact``); a
    named precision is used as asked, the budget counted in its own bytes per voxel."""
    limit = texture_limit() if limit is None else limit
    if request == "auto":
        return fit_compact(volume, limit, budget_bytes)
    scaled = budget_bytes * 4 // PRECISIONS[request].bytes_per_voxel  # fit() counts 4 bytes a voxel
    shown, level = fit(volume, limit, scaled)
    return shown, level, request
