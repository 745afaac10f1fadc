"""Baking a series (grid files, particle snapshots, mesh time steps) to a folder of VDBs,
one a step, as ``volviz bake`` and ``volviz.bake`` do (runs in the Blender session)."""

from __future__ import annotations

from ..core import defaults
from ..core.errors import OptionError


def bake(
    series,
    out,
    *,
    kind=None,
    name=None,
    fields=None,
    resolution=None,
    voxel_size=None,
    bounds=None,
    origin=None,
    backend=defaults.BACKEND,
    stride: int = 1,
    scheduler=None,
    workers=None,
):
    """Bake ``series`` (a file with time steps, a pattern, a .pvd) into ``out``; steps whose
    file is up to date are kept. On a Dask cluster with ``scheduler`` (an address) or
    ``workers`` (a local cluster of that many processes). A ``BakeResult``."""
    from ..addon.bridge.import_series import bake_series
    from ..core.bake_options import BakeOptions
    from ..core.file_kinds import kind_of
    from ..core.time_series import find_series

    kind_found = kind or kind_of(find_series(series)[0].path)
    given = {"--resolution": resolution, "--bounds": bounds} if kind_found == "grid" else {"--origin": origin}
    ignored = [flag for flag, value in given.items() if value is not None]
    if ignored:
        use = (
            "a grid series is placed by --voxel-size and --origin" if kind_found == "grid" else "--origin places grids"
        )
        raise OptionError(f"{', '.join(ignored)} would be ignored for a {kind_found} series ({use})", element="bake")
    options = BakeOptions(
        fields=tuple(fields) if fields else None,
        resolution=resolution or defaults.RESOLUTION,
        voxel_size=voxel_size,
        bounds=bounds,
        backend=backend,
        origin=tuple(origin) if origin is not None else None,
    )
    client = cluster = None
    if scheduler or workers is not None:
        from ..addon.bridge.dask_bake import open_client

        client, cluster = open_client(scheduler, workers)
    try:
        return bake_series(
            series, out, name=name, kind=kind, options=options, show_progress=True, client=client, stride=stride
        )
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
