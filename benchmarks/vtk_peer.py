"""VTK's volume mappers on the same volume, view and transfer function (run as a
subprocess by preview_benchmark.py, so VTK's OpenGL context stays apart from Blender's).

Usage: python vtk_peer.py SPEC.json  -> prints one JSON line with timings; writes images as .npy
"""

from __future__ import annotations

import json
import os
import sys
import time

import harness
import numpy as np

vtk = harness.import_vtk()
from vtk.util import numpy_support  # noqa: E402  (after the window's set-up)


def image_data(volume: np.ndarray, spacing, origin):
    image = vtk.vtkImageData()
    image.SetDimensions(*volume.shape)
    image.SetSpacing(*spacing)
    image.SetOrigin(*origin)
    # VTK stores x fastest: Fortran order of the [i, j, k] array.
    scalars = numpy_support.numpy_to_vtk(np.ravel(volume, order="F"), deep=True, array_type=vtk.VTK_FLOAT)
    image.GetPointData().SetScalars(scalars)
    return image


def volume_property(spec, opaque: bool = False):
    colors = vtk.vtkColorTransferFunction()
    opacity = vtk.vtkPiecewiseFunction()
    # The TF table: colour and extinction sigma (1/m) at values; VTK's scalar
    # opacity is opacity per unit distance d: a = 1 - exp(-sigma d).
    d = spec["opacity_unit_distance"]
    for value, (r, g, b), sigma in zip(spec["tf_values"], spec["tf_colors"], spec["tf_sigma"], strict=True):
        colors.AddRGBPoint(value, r, g, b)
        opacity.AddPoint(value, 1.0 if opaque else 1.0 - np.exp(-sigma * d))
    prop = vtk.vtkVolumeProperty()
    prop.SetColor(colors)
    prop.SetScalarOpacity(opacity)
    prop.SetScalarOpacityUnitDistance(d)
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOff()
    return prop


def render(spec, mapper_name: str, mode: str):
    volume = np.load(spec["volume"])
    mapper = vtk.vtkFixedPointVolumeRayCastMapper() if mapper_name == "fixed_point" else vtk.vtkGPUVolumeRayCastMapper()
    mapper.SetInputData(image_data(volume, spec["spacing"], spec["origin"]))
    mapper.SetAutoAdjustSampleDistances(False)
    mapper.SetSampleDistance(spec["sample_distance"])
    if mapper_name == "fixed_point":
        mapper.SetNumberOfThreads(os.cpu_count() or 2)
    # MIP shows the TF colour of the maximum, as VolViz does: full opacity.
    prop = volume_property(spec, opaque=(mode == "mip"))
    if mode == "composite_shaded":
        # VolViz's shading coefficients (core.lighting.Shading's defaults), VTK's headlight.
        prop.ShadeOn()
        prop.SetAmbient(0.3)
        prop.SetDiffuse(0.7)
        prop.SetSpecular(0.3)
        prop.SetSpecularPower(32.0)
    if mode == "mip":
        mapper.SetBlendModeToMaximumIntensity()
    elif mode == "iso":
        mapper.SetBlendModeToIsoSurface()
        prop.GetIsoSurfaceValues().SetValue(0, spec["iso"])
    else:
        mapper.SetBlendModeToComposite()
    actor = vtk.vtkVolume()
    actor.SetMapper(mapper)
    actor.SetProperty(prop)
    renderer, window = harness.vtk_offscreen(spec["width"], spec["height"], background=(0, 0, 0))
    renderer.AddVolume(actor)
    harness.vtk_view(renderer, spec)
    window.Render()  # first frame: uploads and compiles, not timed
    times, cpu = [], []
    for _ in range(spec["repeats"]):
        t, c = time.perf_counter(), time.process_time()
        window.Render()
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return min(times), float(np.median(cpu)), harness.vtk_rgb(window)


def main(spec_path: str) -> None:
    spec = json.loads(open(spec_path).read())
    results = {}
    for mapper_name, mode in spec["runs"]:
        try:
            seconds, cpu, rgb = render(spec, mapper_name, mode)
        except Exception as err:  # a mapper that cannot run here is reported, not fatal
            results[f"{mapper_name}:{mode}"] = {"error": f"{type(err).__name__}: {err}"}
            continue
        image_path = f"{spec['out_prefix']}_{mapper_name}_{mode}.npy"
        np.save(image_path, rgb.astype(np.float32))
        results[f"{mapper_name}:{mode}"] = {"seconds": seconds, "cpu_seconds": cpu, "image": image_path}
    print(json.dumps(results))


if __name__ == "__main__":
    main(sys.argv[1])
