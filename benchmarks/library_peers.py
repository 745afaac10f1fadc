"""The library benchmark's peers, each in one Python process as its users script it: read
the grid file, render it off screen to an image of the given size, ``--calls`` times in the
same process (the first call pays the imports and the set-up, the later ones not). Prints one
JSON line: the import's seconds and each call's.

    python library_peers.py vtk|pyvista|yt GRID.npy WIDTH HEIGHT CALLS

VTK: vtkFixedPointVolumeRayCastMapper (its fastest mapper on llvmpipe, docs/benchmarks.md).
PyVista: ``Plotter(off_screen=True).add_volume(..., mapper="fixed_point")`` and ``screenshot``
(the fixed-point mapper is its fastest here too). Both sample every half voxel, as VolViz's
default 2 samples per voxel (their default sample distance, one world unit, is a few samples
a ray on this grid), with the distance kept (no automatic coarsening). yt:
``load_uniform_grid``, ``create_scene``, ``Scene.render`` (its own CPU ray caster, which
integrates cell by cell)."""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np
from vtk_first_frame_peer import SPACING  # metres, as the library's side reads the file (voxel_size=0.01)


def _vtk_call(path, width, height):
    from vtk.util import numpy_support
    from vtk_first_frame_peer import ray_cast

    grab, _window = ray_cast(path, width, height, sample_distance=SPACING / 2)
    return numpy_support.vtk_to_numpy(grab.GetOutput().GetPointData().GetScalars())


def _pyvista_call(path, width, height):
    import pyvista

    volume = np.load(path)
    grid = pyvista.ImageData(dimensions=volume.shape, spacing=(SPACING,) * 3)
    grid.point_data["density"] = np.ravel(volume, order="F")
    plotter = pyvista.Plotter(off_screen=True, window_size=(width, height))
    lo, hi = np.percentile(volume, (0.5, 99.5))
    actor = plotter.add_volume(
        grid, scalars="density", cmap="gray", clim=(lo, hi), mapper="fixed_point", opacity="linear"
    )
    actor.mapper.SetSampleDistance(SPACING / 2)
    actor.mapper.AutoAdjustSampleDistancesOff()
    image = plotter.screenshot(return_img=True)
    plotter.close()
    return image


def _yt_call(path, width, height):
    import yt

    yt.set_log_level(40)
    volume = np.load(path).astype(np.float64)
    extent = SPACING * max(volume.shape)
    ds = yt.load_uniform_grid({"density": (volume, "g/cm**3")}, volume.shape, length_unit=(extent, "m"))
    scene = yt.create_scene(ds, field="density", lens_type="perspective")
    scene.camera.resolution = (width, height)
    return np.asarray(scene.render())


CALLS = {"vtk": _vtk_call, "pyvista": _pyvista_call, "yt": _yt_call}
IMPORTS = {"vtk": "vtk", "pyvista": "pyvista", "yt": "yt"}


def main(argv) -> None:
    peer, path, width, height, calls = argv[0], argv[1], int(argv[2]), int(argv[3]), int(argv[4])
    t = time.perf_counter()
    __import__(IMPORTS[peer])
    imported = time.perf_counter() - t
    times = []
    for _ in range(calls):
        t = time.perf_counter()
        image = CALLS[peer](path, width, height)
        times.append(time.perf_counter() - t)
    print(json.dumps({"import": imported, "calls": times, "image_mean": float(np.asarray(image, np.float64).mean())}))


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    main(sys.argv[1:])
