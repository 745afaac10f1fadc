"""VTK playing the same volume series: read each step's .vti (vtkXMLImageDataReader) and
render it with the fixed-point ray caster (the fastest VTK mapper here), in its own process.
Called by playback_benchmark.py:

    python vtk_playback_peer.py SPEC.json   -> one JSON line: decode and render seconds per step
"""

from __future__ import annotations

import json
import os
import sys
import time

import harness
import numpy as np
from vtk_peer import volume_property

vtk = harness.import_vtk()


def main(spec_path: str) -> None:
    spec = json.loads(open(spec_path).read())
    mapper = vtk.vtkFixedPointVolumeRayCastMapper()
    mapper.SetAutoAdjustSampleDistances(False)
    mapper.SetSampleDistance(spec["sample_distance"])
    mapper.SetNumberOfThreads(os.cpu_count() or 2)
    actor = vtk.vtkVolume()
    actor.SetMapper(mapper)
    actor.SetProperty(volume_property(spec))
    renderer, window = harness.vtk_offscreen(spec["width"], spec["height"])
    renderer.AddVolume(actor)
    harness.vtk_view(renderer, spec)
    decode, draw = [], []
    for k, path in enumerate(spec["files"] * 2):  # the second pass is timed (the first warms up)
        t = time.perf_counter()
        reader = vtk.vtkXMLImageDataReader()
        reader.SetFileName(path)
        reader.Update()
        t1 = time.perf_counter()
        mapper.SetInputData(reader.GetOutput())
        window.Render()
        t2 = time.perf_counter()
        if k >= len(spec["files"]):
            decode.append(t1 - t)
            draw.append(t2 - t1)
    print(
        json.dumps(
            {
                "decode": float(np.median(decode)),
                "draw": float(np.median(draw)),
                "version": vtk.vtkVersion.GetVTKVersion(),
            }
        )
    )


if __name__ == "__main__":
    main(sys.argv[1])
