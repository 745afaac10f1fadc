"""VTK from a grid file to its first image, in one process: read the array, ray-cast it
off screen with vtkFixedPointVolumeRayCastMapper (composite, its own grey TF over the
0.5-99.5 percentiles, its own camera), write a PNG. first_frame_benchmark.py and
engines_benchmark.py time this process, its Python start included:

    python vtk_first_frame_peer.py GRID.npy WIDTH HEIGHT OUT.png
"""

from __future__ import annotations

import os
import sys

import harness
import numpy as np

SPACING = 0.01  # metres per voxel, as VolViz's side reads the file


def ray_cast(path, width: int, height: int, sample_distance: float | None = None):
    """The grid file ray-cast off screen (composite, a grey TF over the 0.5-99.5 percentiles,
    VTK's own camera); ``sample_distance`` in world units (default VTK's own, one unit, with
    its automatic coarsening). (the window's image, a vtkWindowToImageFilter updated; the
    window, which the image needs alive until it is read)."""
    vtk = harness.import_vtk()
    from vtk.util import numpy_support

    volume = np.load(path)
    image = vtk.vtkImageData()
    image.SetDimensions(*volume.shape)
    image.SetSpacing(SPACING, SPACING, SPACING)
    image.GetPointData().SetScalars(numpy_support.numpy_to_vtk(np.ravel(volume, order="F"), deep=True))
    lo, hi = np.percentile(volume, (0.5, 99.5))
    colors = vtk.vtkColorTransferFunction()
    colors.AddRGBPoint(lo, 0, 0, 0)
    colors.AddRGBPoint(hi, 1, 1, 1)
    opacity = vtk.vtkPiecewiseFunction()
    opacity.AddPoint(lo, 0.0)
    opacity.AddPoint(hi, 0.2)
    prop = vtk.vtkVolumeProperty()
    prop.SetColor(colors)
    prop.SetScalarOpacity(opacity)
    prop.SetInterpolationTypeToLinear()
    mapper = vtk.vtkFixedPointVolumeRayCastMapper()
    if sample_distance is not None:
        mapper.SetSampleDistance(sample_distance)
        mapper.AutoAdjustSampleDistancesOff()
    mapper.SetInputData(image)
    mapper.SetNumberOfThreads(os.cpu_count() or 2)
    actor = vtk.vtkVolume()
    actor.SetMapper(mapper)
    actor.SetProperty(prop)
    renderer, window = harness.vtk_offscreen(width, height)
    renderer.AddVolume(actor)
    renderer.ResetCamera()
    window.Render()
    grab = vtk.vtkWindowToImageFilter()
    grab.SetInput(window)
    grab.Update()
    return grab, window


def main(argv) -> None:
    path, width, height, out = argv[0], int(argv[1]), int(argv[2]), argv[3]
    vtk = harness.import_vtk()
    grab, _window = ray_cast(path, width, height)
    writer = vtk.vtkPNGWriter()
    writer.SetFileName(out)
    writer.SetInputConnection(grab.GetOutputPort())
    writer.Write()


if __name__ == "__main__":
    main(sys.argv[1:])
