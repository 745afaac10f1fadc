"""OpenVDB files to Volumes: float grids read densely over their active box, or as the
preview draws them (a cloud too big for its box as its stored bricks, kept in the brick
cache), their boxes, inside masks and world units from the metadata VolViz wrote."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from ...core.empty_space import BRICK
from ...core.errors import VolVizError
from ...core.memory_budget import available_memory_bytes
from ...core.progress import run_steps, run_with_progress
from ...core.readers.input_checks import check_allocation
from ...core.readers.placement import Placement
from ...core.sparse_volume import STORED, SparseVolume, brick_grid, collect_bricks, slab_shape
from ...core.volume import SHARED_INSIDE, Volume, inside_grid_name, is_auxiliary_grid, unit_box_matrix
from .vdb_format import (
    CHANNEL_COLOR_METADATA,
    CHANNEL_METADATA,
    DATA_MAX_METADATA,
    DATA_MIN_METADATA,
    LENGTH_UNIT_METADATA,
    MAGNIFICATION_METADATA,
    METRES_PER_UNIT_METADATA,
    openvdb_module,
)


def _affine_of(grid) -> np.ndarray:
    transform = grid.transform
    origin = np.asarray(transform.indexToWorld((0, 0, 0)), dtype=np.float64)
    affine = np.eye(4)
    for axis in range(3):
        unit = [0, 0, 0]
        unit[axis] = 1
        affine[:3, axis] = np.asarray(transform.indexToWorld(tuple(unit))) - origin
    affine[:3, 3] = origin
    return affine


def _float_grids(path, grid_name: str | None = None) -> list:
    """The float grids of a .vdb file (only ``grid_name``'s data read when given)."""
    from ...core.readers.vdb_header import check_vdb_file

    check_vdb_file(path)
    vdb = openvdb_module()
    path = Path(path)
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    try:
        grids = None
        if grid_name is not None:  # only that grid's data is read (a file may hold many fields)
            try:
                grids = [vdb.read(str(path), grid_name)]
            except KeyError:
                grids = []
        if grids is None:
            grids, _metadata = vdb.readAll(str(path))
    except Exception as err:  # openvdb raises its own IoError/ValueError types
        raise VolVizError(f"not a readable OpenVDB file ({err})", path=path) from None
    grids = [
        g
        for g in grids
        if (g.name == grid_name if grid_name is not None else not is_auxiliary_grid(g.name))
        and g.valueTypeName in ("float", "double")
    ]
    if not grids:
        wanted = f"a float grid named {grid_name!r}" if grid_name else "a float grid"
        raise VolVizError(f"has no {wanted}", path=path)
    return grids


def read_vdb_vectors(path, grid_name: str | None = None, *, none_ok: bool = False) -> list:
    """The Vec3s (and Vec3d) grids of a .vdb file as dense ``VectorVolume``s over their data
    box (VolViz's files) or their active voxels' box and one voxel beyond (others'); a file
    without one is an error unless ``none_ok`` (then [])."""
    from ...core.vector_fields import VectorVolume

    vdb = openvdb_module()
    path = Path(path)
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    try:
        grids, _metadata = vdb.readAll(str(path))
    except Exception as err:  # openvdb raises its own IoError/ValueError types
        raise VolVizError(f"not a readable OpenVDB file ({err})", path=path) from None
    grids = [g for g in grids if g.valueTypeName in ("vec3s", "vec3d") and grid_name in (None, g.name)]
    if not grids and none_ok:
        return []
    if not grids:
        named = f" named {grid_name!r}" if grid_name else ""
        raise VolVizError(f"holds no vector grid{named} (vec3s, vec3d)", path=path)
    fields = []
    for grid in grids:
        lo, shape = _active_box(grid)
        check_allocation(shape, path, f"grid {grid.name!r}", 12)  # three float32 a voxel
        data = np.zeros((*shape, 3), np.float32)
        grid.copyToArray(data, ijk=tuple(int(v) for v in lo))
        affine = _affine_of(grid) @ _translation(lo)
        units = grid["units"] if "units" in grid else ""
        try:
            fields.append(VectorVolume(data, affine, grid.name or "velocity", units))
        except VolVizError as err:
            raise VolVizError(err.reason, path=path, element=f"grid {grid.name!r}") from None
    return fields


def _active_box(grid) -> tuple[np.ndarray, tuple[int, int, int]]:
    """(first voxel, shape) of the box a grid is read and drawn over: its active voxels'
    bounding box (``_drawn_box``)."""
    lo, hi = grid.evalActiveVoxelBoundingBox()
    return _drawn_box(lo, hi, grid)


def _drawn_box(lo, hi, grid) -> tuple[np.ndarray, tuple[int, int, int]]:
    """(first voxel, shape) of the box over which a grid whose active voxels span index
    ``lo`` .. ``hi`` (inclusive) is read and drawn: that box and one voxel of the background
    beyond it on every side (the voxels a renderer interpolates with at its faces), within
    the data's box where VolViz wrote the file (``_ringed_grid``: its ring is no data). One
    voxel at the origin for an empty grid."""
    lo, hi = np.asarray(lo, dtype=np.int64) - 1, np.asarray(hi, dtype=np.int64) + 1
    data = _data_box(grid)
    if data is not None:
        lo, hi = np.maximum(lo, data[0]), np.minimum(hi, data[1])
    if np.any(hi < lo):  # no active voxels (within the data)
        lo, hi = np.zeros(3, np.int64), np.zeros(3, np.int64)
    return lo, tuple(int(v) for v in hi - lo + 1)


def _data_box(grid) -> tuple[np.ndarray, np.ndarray] | None:
    """(first, last voxel) of the data VolViz wrote in ``grid`` (a grid or its metadata), or
    None for a file written elsewhere (or metadata that is no box of whole voxels)."""
    if DATA_MIN_METADATA not in grid or DATA_MAX_METADATA not in grid:
        return None
    try:
        lo, hi = (np.asarray(grid[key], dtype=np.float64) for key in (DATA_MIN_METADATA, DATA_MAX_METADATA))
    except (TypeError, ValueError):
        return None
    if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite(lo) & np.isfinite(hi)) or np.any(hi < lo):
        return None
    if np.any(lo != np.round(lo)) or np.any(hi != np.round(hi)):
        return None
    return lo.astype(np.int64), hi.astype(np.int64)


def _volume_of(grid, array, lo, path, cls=Volume, **fields):
    affine = _affine_of(grid) @ _translation(lo)
    units = grid["units"] if "units" in grid else ""
    magnification = _magnification_of(grid)
    if cls is Volume:
        fields.update(_channel_of(grid))
        fields.update(_length_unit_of(grid))
    try:
        return cls(
            index_to_world=affine,
            field_name=grid.name or "density",
            units=units,
            magnification=magnification,
            **fields,
            **array,
        )
    except VolVizError as err:
        raise VolVizError(err.reason, path=path, element=f"grid {grid.name!r}") from None


def _channel_of(grid) -> dict:
    """The microscopy channel a VolViz import wrote on ``grid`` (its index and colour), as
    Volume fields; none for other grids (or metadata that is no channel)."""
    out = {}
    try:
        if CHANNEL_METADATA in grid:
            out["channel"] = max(int(grid[CHANNEL_METADATA]), -1)
        if CHANNEL_COLOR_METADATA in grid:
            color = tuple(float(c) for c in grid[CHANNEL_COLOR_METADATA])
            if len(color) == 3 and all(math.isfinite(c) and 0.0 <= c <= 1.0 for c in color):
                out["channel_color"] = color
    except (TypeError, ValueError):
        return {}
    return out


def _length_unit_of(grid) -> dict:
    """The world unit a VolViz import wrote on ``grid`` (LENGTH_UNIT_METADATA: particles kept in
    their file's Mpc) as Volume fields; none for other grids (or metadata that is no unit)."""
    if LENGTH_UNIT_METADATA not in grid:
        return {}
    unit = grid[LENGTH_UNIT_METADATA]
    try:
        metres = float(grid[METRES_PER_UNIT_METADATA]) if METRES_PER_UNIT_METADATA in grid else 1.0
    except (TypeError, ValueError):
        metres = 1.0
    if not isinstance(unit, str) or not unit.strip():
        return {}
    metres = metres if math.isfinite(metres) and metres > 0 else 1.0
    return {"length_unit": unit, "world_unit": unit, "world_scale": metres}


_world_units: dict = {}  # (path, size, mtime, field) -> the grid's world unit ("" for metres)


def world_unit_of(path, field_name: str) -> str:
    """The unit of a .vdb grid's world coordinates where they are not metres (its
    LENGTH_UNIT_METADATA: "Mpc" for particles kept in their file's Mpc), "" for metres, from
    the grid's metadata alone; cached while the file stays the same (the scale bar asks at
    every redraw)."""
    path = Path(path)
    try:
        stat = path.stat()
    except OSError:
        return ""
    key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns, field_name)
    if key not in _world_units:
        try:
            vdb = openvdb_module()
            headers = vdb.readAllGridMetadata(str(path))
            header = next((h for h in headers if h.name == field_name), headers[0] if headers else None)
            unit = _length_unit_of(header).get("world_unit", "") if header is not None else ""
        except Exception:  # openvdb's own error types: a file it cannot read states no unit
            unit = ""
        _world_units[key] = unit
    return _world_units[key]


def _magnification_of(grid) -> float:
    """The magnification a VolViz import wrote on ``grid`` (1 where none, or not a positive
    finite number: a file written elsewhere)."""
    value = grid[MAGNIFICATION_METADATA] if MAGNIFICATION_METADATA in grid else 1.0
    try:
        value = float(value)
    except (TypeError, ValueError):
        return 1.0
    return value if math.isfinite(value) and value > 0 else 1.0


def _dense_volume(grid, path: Path) -> Volume:
    """A float grid as a dense Volume over its active bounding box (refused when that box
    cannot fit in memory), with the ``active`` mask of its inside grid where the file has one."""
    lo, shape = _active_box(grid)
    _check_dense_box(grid, shape, path)
    array = np.zeros(shape, dtype=np.float32)
    grid.copyToArray(array, ijk=tuple(int(v) for v in lo))
    inside = _inside_grid(path, grid.name)
    if inside is None:
        return _volume_of(grid, {"data": array}, lo, path)
    mask = np.zeros(shape, dtype=np.float32)
    inside.copyToArray(mask, ijk=tuple(int(v) for v in lo))
    return _volume_of(grid, {"data": array}, lo, path, active=mask > 0.5, zeros_inside=True)


_inside_names: dict = {}  # (path, size, mtime, field) -> the inside grid's name or None


def inside_grid_of(path, field_name: str) -> str | None:
    """The name of the inside grid a .vdb holds for ``field_name`` (its own, or the one its
    mesh's fields share), or None; from the grids' metadata, cached while the file stays the
    same (the material asks on every TF edit)."""
    path = Path(path)
    try:
        stat = path.stat()
    except OSError:
        return None
    key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns, field_name)
    if key not in _inside_names:
        try:
            names = {header.name for header in openvdb_module().readAllGridMetadata(str(path))}
        except Exception:  # openvdb's own error types: an unreadable file has no mask to use
            names = set()
        wanted = (inside_grid_name(field_name), SHARED_INSIDE)
        _inside_names[key] = next((n for n in wanted if n in names), None)
    return _inside_names[key]


def _inside_grid(path: Path, field_name: str):
    """The inside grid written beside ``field_name`` (an FE field with holes: its own, or the
    one its mesh's fields share), or None."""
    name = inside_grid_of(path, field_name)
    if name is None:
        return None
    try:
        return openvdb_module().read(str(path), name)
    except Exception:  # openvdb's own error types: a damaged helper grid means no holes drawn
        return None


def read_vdb(path, grid_name: str | None = None) -> list[Volume]:
    """Float grids of a .vdb file as dense Volumes over their active bounding box."""
    path = Path(path)
    return [_dense_volume(grid, path) for grid in _float_grids(path, grid_name)]


def read_vdb_placed(
    path, grid_name: str | None = None, *, voxel_size=None, origin=None, scale=None, sparse=False, progress=False
) -> list:
    """A .vdb file's float grids as an import reads them: dense (``read_vdb``), or with
    ``sparse`` and no ``scale`` as the preview draws them (``read_vdb_drawable``, a progress
    bar when ``progress``); placed by the user's ``voxel_size`` and ``origin`` over the
    file's own placement where given, and scaled by ``scale`` metres per file unit."""
    volumes = (
        read_vdb_drawable(path, grid_name, progress=progress) if sparse and scale is None else read_vdb(path, grid_name)
    )
    if voxel_size is not None or origin is not None:  # the user's placement over the file's
        given = Placement(voxel_size=voxel_size, origin=origin)
        volumes = [dataclasses.replace(v, index_to_world=given.affine(v.index_to_world)) for v in volumes]
    if scale is None:
        return volumes
    factor = Placement(scale=scale).world_scale(path=path)
    return [
        dataclasses.replace(v, index_to_world=np.diag([factor] * 3 + [1.0]) @ v.index_to_world, world_scale=factor)
        for v in volumes
    ]


# The preview draws a grid from its stored bricks (``SparseVolume``) rather than densely when
# its dense texture would not fit and its leaves fill under this fraction of its box (beyond,
# a dense texture at 16 bits or halved is as good and simpler).
SPARSE_FILL = 0.25


def read_vdb_drawable(
    path, grid_name: str | None = None, budget_bytes: int | None = None, progress: bool = False
) -> list[Volume | SparseVolume]:
    """Float grids of a .vdb file as the preview draws them: each dense over its active box
    (``read_vdb``) when that fits ``budget_bytes`` (the GPU budget) at float32 and in memory;
    else, when its leaves fill little of the box (a cloud in a large extent), its stored
    bricks (``scan_vdb_bricks``, with a progress bar on the command line when ``progress``);
    else dense, for the preview to halve. Bricks read once are kept in the brick cache
    (``brick_cache``) and read from it while the VDB stays the same."""
    from ...gpu_shaders.volume_fit import MAX_3D_TEXTURE_SIZE, PREVIEW_MEMORY_BUDGET

    budget = PREVIEW_MEMORY_BUDGET if budget_bytes is None else budget_bytes
    path = Path(path)
    volumes = []
    for grid in _float_grids(path, grid_name):
        _lo, shape = _active_box(grid)
        dense_bytes = 4 * math.prod(shape)
        fits_memory = dense_bytes <= available_memory_bytes() // 4
        fits_dense = dense_bytes <= budget and max(shape) <= MAX_3D_TEXTURE_SIZE and fits_memory
        if fits_dense or grid.leafCount() * 512 / math.prod(shape) > SPARSE_FILL:
            volumes.append(_dense_volume(grid, path))
            continue
        volumes.append(_cached_bricks(path, grid, budget, progress))
    return volumes


def _cached_bricks(path: Path, grid, budget: int, progress: bool) -> SparseVolume:
    """A grid's stored bricks from the brick cache, else scanned (``scan_vdb_bricks``) and
    cached; a cached entry past ``budget`` is scanned again, for the scan's own refusal."""
    from ...core import brick_cache

    cached = brick_cache.read(path, grid.name)
    if cached is not None and cached.stored_bytes <= budget:
        return cached
    scan = scan_vdb_bricks(path, grid, budget)
    volume = run_with_progress(scan, f"bricks of {grid.name or 'the grid'}") if progress else run_steps(scan)
    brick_cache.write(path, grid.name, volume)
    return volume


def read_vdb_preview(
    path, grid_name: str | None = None, budget_bytes: int | None = None, progress: bool = False
) -> Volume | SparseVolume:
    """The first float grid of a .vdb file (``grid_name``'s when given) as the preview draws
    it (``read_vdb_drawable``; the texture limit taken is OpenGL 4's 2048, so this runs
    without the GPU: the GPU's own limit is checked when the atlas is made)."""
    return read_vdb_drawable(path, grid_name, budget_bytes, progress)[0]


def scan_vdb_bricks(path, grid, budget_bytes: int):
    """Step generator (layers of bricks done, total) returning a float grid's ``SparseVolume``
    over its active box, read piece by piece where OpenVDB's tree holds anything but the
    background (``_occupied_pieces``), never the whole box. Refused, before reading, when
    its active voxels alone would be bricks past ``budget_bytes``, and when the stored
    bricks pass it."""
    path = Path(path)
    lo, shape = _active_box(grid)
    background = float(grid.background)
    element = f"grid {grid.name!r}"
    brick_bytes = 4 * STORED**3
    least = math.ceil(int(grid.activeVoxelCount()) / 512) * brick_bytes  # each brick holds at most 512
    if least > budget_bytes:
        raise VolVizError(
            f"its {int(grid.activeVoxelCount()):,} active voxels need at least {least / 2**30:.2f} GiB of bricks, "
            f"past the preview's {budget_bytes / 2**30:.2f} GiB",
            path=path,
            element=element,
        )
    _check_brick_index(shape, budget_bytes, path, element)
    layers = brick_grid(shape)[0]
    steps = collect_bricks(_occupied_pieces(grid, lo, shape), background, tuple(int(v) for v in lo))
    shown = 0  # the last layer reported: one step a layer, not one a tile
    while True:
        try:
            done, kept = next(steps)
        except StopIteration as finished:
            coords, bricks = finished.value
            break
        except VolVizError as err:  # a voxel that is not finite
            raise VolVizError(err.reason, path=path, element=element) from None
        if kept * brick_bytes > budget_bytes:
            raise VolVizError(
                f"its stored bricks pass the preview's {budget_bytes / 2**30:.2f} GiB ({kept:,} bricks of "
                f"{STORED}^3 voxels by layer {done} of {layers}): the cloud fills too much of its box",
                path=path,
                element=element,
            )
        if done != shown:
            shown = done
            yield done, layers
    bricks = {"coords": coords, "bricks": bricks}
    return _volume_of(grid, bricks, lo, path, SparseVolume, shape=shape, background=background)


# A layer of bricks is read in tiles of TILE_BRICKS^2 bricks across (128 voxels: what one
# node of OpenVDB's lower internal level spans, in its default tree).
TILE_BRICKS = 16


def _background_regions(grid, lo, shape) -> tuple[int, np.ndarray, np.ndarray]:
    """(span, first, occupied): OpenVDB's tree cut into the regions its lower internal nodes
    span (128^3 voxels in the default 5-4-3 tree, aligned at multiples of the span), over the
    box and one voxel past it; ``occupied[r]`` False where region ``first + r`` is one tile of
    the background (no node below the upper internal level: nothing stored there), found by
    one accessor query a region (``getValueDepth``)."""
    dims = grid.nodeLog2Dims()
    span = 1 << (int(dims[-1]) + int(dims[-2]))
    tile_depth = len(dims) - 3  # a value at this depth or above is a tile of a region or larger
    first = np.floor_divide(lo, span)
    last = np.floor_divide(np.asarray(lo) + np.asarray(shape), span)  # the apron voxel past the box
    accessor = grid.getConstAccessor()
    background = grid.background
    occupied = np.ones(tuple(int(v) for v in last - first + 1), dtype=bool)
    for r in np.ndindex(occupied.shape):
        ijk = tuple(int(v) for v in (first + r) * span)
        if accessor.getValueDepth(ijk) <= tile_depth:
            occupied[r] = accessor.getValue(ijk) != background
    return span, first, occupied


def _occupied_pieces(grid, lo, shape):
    """The pieces ``collect_bricks`` takes, (bx, by, bz, slab), for the tiles of each layer of
    bricks (TILE_BRICKS^2 bricks across, their stored windows) that meet a region of the tree
    holding anything but the background (``_background_regions``); the others are
    background throughout and never read. Each tile is copied out of the grid by OpenVDB
    (``copyToArray``)."""
    span, first, occupied = _background_regions(grid, lo, shape)
    lo = np.asarray(lo, dtype=np.int64)
    bricks = brick_grid(shape)

    def regions(axis, start_voxel, stop_voxel):
        """The region indices (into ``occupied``) along ``axis`` that box voxels [start, stop] meet."""
        a = (lo[axis] + start_voxel) // span - first[axis]
        b = (lo[axis] + stop_voxel) // span - first[axis]
        return slice(int(a), int(b) + 1)

    tiles_y = range(0, bricks[1], TILE_BRICKS)
    tiles_z = range(0, bricks[2], TILE_BRICKS)
    buffers = {}
    for bx in range(bricks[0]):
        in_layer = occupied[regions(0, BRICK * bx, BRICK * bx + BRICK)].any(axis=0)
        for by in tiles_y:
            ny = min(TILE_BRICKS, bricks[1] - by)
            rows = in_layer[regions(1, BRICK * by, BRICK * (by + ny))]
            for bz in tiles_z:
                nz = min(TILE_BRICKS, bricks[2] - bz)
                if not rows[:, regions(2, BRICK * bz, BRICK * (bz + nz))].any():
                    continue
                slab = buffers.get((ny, nz))
                if slab is None:
                    slab = buffers[(ny, nz)] = np.empty((STORED, BRICK * ny + 1, BRICK * nz + 1), dtype=np.float32)
                grid.copyToArray(slab, ijk=tuple(int(v) for v in lo + (BRICK * bx, BRICK * by, BRICK * bz)))
                yield bx, by, bz, slab
        yield bx, 0, 0, _EMPTY_PIECE  # the layer is done (progress), nothing more in it


# A piece with no bricks: what _occupied_pieces yields at the end of each layer.
_EMPTY_PIECE = np.zeros((STORED, 1, 1), dtype=np.float32)


def _check_brick_index(shape, budget_bytes: int, path, element: str) -> None:
    """Refuse a box whose brick index (one texel a brick) would not be one 3D texture within
    a quarter of the budget, or whose slabs (one layer of bricks across the box) would not fit
    in a quarter of the memory available: two voxels 10^6 apart are a box of 125,001 bricks a
    side, stored or not."""
    from ...gpu_shaders.volume_fit import MAX_3D_TEXTURE_SIZE

    bricks = brick_grid(shape)
    index_bytes = 4 * math.prod(bricks)
    slab_bytes = 4 * math.prod(slab_shape(shape))
    box = " x ".join(str(n) for n in shape)
    if max(bricks) > MAX_3D_TEXTURE_SIZE or index_bytes > budget_bytes // 4:
        raise VolVizError(
            f"its active voxels span a box of {box} voxels: the index of its {BRICK}^3 bricks "
            f"({' x '.join(str(n) for n in bricks)}, {index_bytes / 2**20:,.0f} MiB) does not fit the GPU",
            path=path,
            element=element,
        )
    if slab_bytes > available_memory_bytes() // 4:
        raise VolVizError(
            f"its active voxels span a box of {box} voxels: one layer of bricks across it is "
            f"{slab_bytes / 2**30:.1f} GiB, past a quarter of the memory available",
            path=path,
            element=element,
        )


def _check_dense_box(grid, shape, path) -> None:
    """Refuse, before allocating, a grid whose active voxels' bounding box does not fit in
    memory as float32: VDBs are read densely over that box, so two active voxels far apart,
    or one large active tile, would be a box of petabytes. The error gives the active count."""
    try:
        check_allocation(shape, path, f"grid {grid.name!r}")
    except VolVizError as err:
        active = int(grid.activeVoxelCount())
        raise VolVizError(
            f"{err.reason}: its {active:,} active voxels span that box, and VolViz reads a VDB densely over it",
            path=path,
            element=err.element,
        ) from None


@dataclasses.dataclass(frozen=True)
class GridBoxes:
    """A float grid's boxes, each as the 4x4 from box fractions [0, 1]^3 to object space.

    drawn : the box ``read_vdb`` reads the grid over (the ``unit_box_to_world`` of its Volume)
    data : the box of the data VolViz wrote (``_ringed_grid``), or None for a file written elsewhere
    ring : whether the data's ring holds anything but the background (a face of the data not 0)
    """

    drawn: np.ndarray
    data: np.ndarray | None
    ring: bool


def read_vdb_box(path, grid_name: str | None = None) -> GridBoxes:
    """A float grid's boxes (``GridBoxes``) from the file's metadata alone (the bounding box
    OpenVDB stores with each grid; no voxel is read)."""
    vdb = openvdb_module()
    path = Path(path)
    try:
        headers = vdb.readAllGridMetadata(str(path))
        floats = [g for g in headers if g.valueTypeName in ("float", "double")]
        header = next((g for g in floats if grid_name is None or g.name == grid_name), None)
        if header is None:
            raise VolVizError(f"has no float grid named {grid_name!r}" if grid_name else "has no float grid", path=path)
        grid = vdb.readGridMetadata(str(path), header.name)
        lo, hi = np.asarray(grid["file_bbox_min"]), np.asarray(grid["file_bbox_max"])
    except VolVizError:
        raise
    except Exception as err:  # openvdb's own error types; a grid written without its bounding box
        raise VolVizError(f"cannot read the grid's bounding box ({err})", path=path) from None
    affine = _affine_of(grid)
    first, shape = _drawn_box(lo, hi, grid)
    drawn = unit_box_matrix(affine @ _translation(first), shape)
    data = _data_box(grid)
    if data is None:
        return GridBoxes(drawn, None, False)
    ring = bool(np.all(hi >= lo) and (np.any(lo < data[0]) or np.any(hi > data[1])))
    return GridBoxes(drawn, unit_box_matrix(affine @ _translation(data[0]), data[1] - data[0] + 1), ring)


def _translation(offset) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = offset
    return m
