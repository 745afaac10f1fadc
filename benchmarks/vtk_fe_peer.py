"""VTK's probe of an unstructured mesh at given voxel centres, in its own process.
Called by fe_benchmark.py:

    python vtk_fe_peer.py MESH.vtu OUT_PREFIX X0 Y0 Z0 DX NX NY NZ [--repeats N]

Probes point data "f" with vtkProbeFilter on a vtkImageData whose points are the
VolViz voxel centres (origin X0.., spacing DX, NX x NY x NZ points), VTK's SMP
back end on 2 threads. Writes OUT_PREFIX.npy (values, [i, j, k]), OUT_PREFIX_mask.npy
(valid points) and OUT_PREFIX.json (wall and CPU seconds, min of the repeats).
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np


def main(argv):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonCore import vtkSMPTools, vtkVersion
    from vtkmodules.vtkCommonDataModel import vtkImageData
    from vtkmodules.vtkFiltersCore import vtkProbeFilter
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

    vtkSMPTools.SetBackend("STDThread")
    vtkSMPTools.Initialize(2)
    path, prefix = argv[0], argv[1]
    x0, y0, z0, dx = (float(v) for v in argv[2:6])
    nx, ny, nz = (int(v) for v in argv[6:9])
    repeats = int(argv[argv.index("--repeats") + 1]) if "--repeats" in argv else 3
    reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(path)
    reader.Update()
    mesh = reader.GetOutput()
    image = vtkImageData()
    image.SetOrigin(x0, y0, z0)
    image.SetSpacing(dx, dx, dx)
    image.SetDimensions(nx, ny, nz)
    walls, cpus = [], []
    for _ in range(repeats + 1):
        probe = vtkProbeFilter()
        probe.SetInputData(image)
        probe.SetSourceData(mesh)
        t, c = time.perf_counter(), time.process_time()
        probe.Update()
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    out = probe.GetOutput()
    values = vtk_to_numpy(out.GetPointData().GetArray("f")).reshape(nz, ny, nx).transpose(2, 1, 0)
    mask = vtk_to_numpy(out.GetPointData().GetArray(probe.GetValidPointMaskArrayName())).reshape(nz, ny, nx)
    np.save(prefix + ".npy", np.ascontiguousarray(values))
    np.save(prefix + "_mask.npy", np.ascontiguousarray(mask.transpose(2, 1, 0) > 0))
    with open(prefix + ".json", "w") as f:
        json.dump({"wall": min(walls[1:]), "cpu": float(np.median(cpus[1:])), "version": vtkVersion.GetVTKVersion()}, f)


if __name__ == "__main__":
    main(sys.argv[1:])
