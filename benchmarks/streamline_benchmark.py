"""Streamlines: VolViz's CPU integrator (core.streamlines, RK4 at a fixed step and with its
adaptive step) and its GPU pass (gpu_shaders.streamlines, the same scheme in float32) beside
VTK's vtkStreamTracer (RK4, the same fixed step) and yt's Streamlines
(its own RK4 on the same grid, the same step), on the same input: a solid-body rotation
about an axis through the middle of an N^3 grid of spacing 1/N (trilinear interpolation holds
a linear field exactly, so each line's exact path is known: a circle). Seeds uniform in a
ball well inside the box, so no line leaves it; every tool takes the asked steps.

Each line's error: how far its last point is from its seed's exact orbit (height along the
axis and distance from it: independent of how a tool parametrises its line), and from where
the exact circle puts it after the same arc length (the arc each tool reports: VolViz's
integrated arc, VTK's integration time times the speed, yt's summed segment lengths); the
table gives the largest over the lines, the time and the ratio to VolViz's fixed step.

Usage: .venv/bin/python benchmarks/streamline_benchmark.py [--size 256] [--seeds 10000]
       [--steps 1000] [--yt-seeds 1000] [--smoke]
Run it with nothing else of yours running (two cores).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

OMEGA = np.array([0.3, -0.4, 1.0])
SMOKE = {"size": 16, "seeds": 20, "steps": 20, "yt_seeds": 5}


def rotation_grid(n: int):
    """(n, n, n, 3) float32 v = omega x (x - c) on the unit cube (vertex i at i / (n - 1)), c its middle."""
    axis = np.linspace(0.0, 1.0, n)
    c = 0.5
    x, y, z = np.meshgrid(axis - c, axis - c, axis - c, indexing="ij")
    wx, wy, wz = OMEGA
    v = np.empty((n, n, n, 3), np.float32)
    v[..., 0] = wy * z - wz * y
    v[..., 1] = wz * x - wx * z
    v[..., 2] = wx * y - wy * x
    return v, 1.0 / (n - 1)


def seeds_in_ball(count: int, radius: float = 0.3, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(count, 3))
    points *= (radius * rng.uniform(0.2, 1.0, count) ** (1 / 3) / np.linalg.norm(points, axis=1))[:, None]
    return points + 0.5


def orbit_error(seeds: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """How far each end is from its seed's exact orbit (the circle about the axis through the
    seed): its change of height along the axis and of distance from it. Independent of how a
    tool parametrises its line (time, arc length), so every tool is measured alike."""
    k = OMEGA / np.linalg.norm(OMEGA)

    def height_radius(p):
        r = p - 0.5
        h = r @ k
        return h, np.linalg.norm(r - h[:, None] * k, axis=1)

    h0, r0 = height_radius(seeds)
    h1, r1 = height_radius(ends)
    return np.hypot(h1 - h0, r1 - r0)


def exact_end(seeds: np.ndarray, arc: np.ndarray) -> np.ndarray:
    """Where the rotation takes each seed after arc length ``arc`` (Rodrigues' formula)."""
    w = np.linalg.norm(OMEGA)
    k = OMEGA / w
    r = seeds - 0.5
    speed = np.linalg.norm(np.cross(OMEGA, r), axis=1)
    angle = np.divide(arc * w, speed, out=np.zeros_like(arc), where=speed > 0)
    cos, sin = np.cos(angle)[:, None], np.sin(angle)[:, None]
    rotated = r * cos + np.cross(k, r) * sin + k * (r @ k)[:, None] * (1 - cos)
    return rotated + 0.5


def volviz_lines(v, spacing, seeds, steps, step, adaptive_tolerance=None, gpu=False):
    from volviz.core.progress import run_steps
    from volviz.core.streamlines import StreamlineSettings, trace
    from volviz.core.vector_fields import VectorVolume

    field = VectorVolume(v, np.diag([spacing, spacing, spacing, 1.0]))
    if adaptive_tolerance is None:
        settings = StreamlineSettings(step=step, max_step=step, fixed=True, max_steps=steps, min_speed=1e-12)
    else:
        settings = StreamlineSettings(tolerance=adaptive_tolerance, step=step, max_step=8 * step,
                                      max_length=steps * step, max_steps=10 * steps, min_speed=1e-12)  # fmt: skip
    if gpu:
        from volviz.gpu_shaders.gpu_context import init_gpu
        from volviz.gpu_shaders.streamlines import trace_gpu_steps

        init_gpu()
        run_steps(trace_gpu_steps(field, seeds[:64], settings))  # the shader compiled, untimed
    t = time.perf_counter()
    lines = run_steps(trace_gpu_steps(field, seeds, settings)) if gpu else trace(field, seeds, settings)
    elapsed = time.perf_counter() - t
    ends = np.array([line.points[-1] for line in lines])
    arcs = np.array([line.arc[-1] for line in lines])
    points = sum(len(line.points) for line in lines)
    return elapsed, ends, arcs, points


def vtk_lines(v, spacing, seeds, steps, step):
    from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkImageData, vtkPolyData
    from vtkmodules.vtkFiltersFlowPaths import vtkStreamTracer

    n = v.shape[0]
    image = vtkImageData()
    image.SetDimensions(n, n, n)
    image.SetSpacing(spacing, spacing, spacing)
    array = numpy_to_vtk(v.transpose(2, 1, 0, 3).reshape(-1, 3), deep=True)
    array.SetName("v")
    image.GetPointData().SetVectors(array)
    points = vtkPoints()
    points.SetData(numpy_to_vtk(seeds, deep=True))
    source = vtkPolyData()
    source.SetPoints(points)
    tracer = vtkStreamTracer()
    tracer.SetInputData(image)
    tracer.SetSourceData(source)
    tracer.SetIntegratorTypeToRungeKutta4()
    tracer.SetIntegrationDirectionToForward()
    tracer.SetIntegrationStepUnit(vtkStreamTracer.LENGTH_UNIT)
    tracer.SetInitialIntegrationStep(step)
    tracer.SetMinimumIntegrationStep(step)
    tracer.SetMaximumIntegrationStep(step)
    tracer.SetMaximumNumberOfSteps(steps)
    tracer.SetMaximumPropagation(1e30)
    tracer.SetTerminalSpeed(1e-12)
    tracer.SetComputeVorticity(False)
    t = time.perf_counter()
    tracer.Update()
    elapsed = time.perf_counter() - t
    out = tracer.GetOutput()
    xyz = vtk_to_numpy(out.GetPoints().GetData())
    seed_ids = vtk_to_numpy(out.GetPointData().GetArray("SeedIds")) if out.GetPointData().GetArray("SeedIds") else None
    time_array = vtk_to_numpy(out.GetPointData().GetArray("IntegrationTime"))
    ends, arcs = np.full((len(seeds), 3), np.nan), np.zeros(len(seeds))
    lines = out.GetLines()
    lines.InitTraversal()
    from vtkmodules.vtkCommonCore import vtkIdList

    ids = vtkIdList()
    k = 0
    while lines.GetNextCell(ids):
        last = ids.GetId(ids.GetNumberOfIds() - 1)
        seed = int(seed_ids[ids.GetId(0)]) if seed_ids is not None else k
        ends[seed] = xyz[last]
        arcs[seed] = float(time_array[last])  # time; the arc is time times the speed (constant on a circle)
        k += 1
    speed = np.linalg.norm(np.cross(OMEGA, seeds - 0.5), axis=1)
    return elapsed, ends, arcs * speed, len(xyz)


def yt_lines(v, spacing, seeds, steps, step):
    import yt
    from yt.visualization.api import Streamlines

    yt.set_log_level(50)
    n = v.shape[0]
    data = {f"velocity_{c}": (np.ascontiguousarray(v[..., a], dtype=np.float64), "cm/s") for a, c in enumerate("xyz")}
    # yt's uniform grid puts values at cell centres: n cells over [-h/2, 1 + h/2] centre the
    # samples on VolViz's vertices.
    bbox = np.array([[-spacing / 2, 1 + spacing / 2]] * 3)
    ds = yt.load_uniform_grid(data, (n, n, n), length_unit="cm", bbox=bbox)
    names = [("stream", f"velocity_{c}") for c in "xyz"]
    lines = Streamlines(ds, seeds, *names, length=steps * step, dx=step, direction=1)
    t = time.perf_counter()
    lines.integrate_through_volume()
    elapsed = time.perf_counter() - t
    ends, arcs, points = np.full((len(seeds), 3), np.nan), np.zeros(len(seeds)), 0
    for k, stream in enumerate(lines.streamlines):
        stream = np.asarray(stream)
        good = stream[np.all(np.isfinite(stream), axis=1)]
        good = good[np.any(good != 0, axis=1)] if len(good) else good
        points += len(good)
        ends[k] = good[-1]
        arcs[k] = np.linalg.norm(np.diff(good, axis=0), axis=1).sum()
    return elapsed, ends, arcs, points


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--seeds", type=int, default=10_000)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--yt-seeds", type=int, default=1000)
    parser.add_argument("--tolerances", type=float, nargs="+", default=[1e-6, 1e-9], help="adaptive runs' tolerances")
    parser.add_argument("--smoke", action="store_true")
    args = parser.parse_args(argv)
    if args.smoke:
        for key, value in SMOKE.items():
            setattr(args, key, value)
    v, spacing = rotation_grid(args.size)
    step = 0.5 * spacing
    seeds = seeds_in_ball(args.seeds)
    rows = []
    t_fixed, ends, arcs, points = volviz_lines(v, spacing, seeds, args.steps, step)
    rows.append(("VolViz CPU, RK4 fixed step", args.seeds, t_fixed, ends, arcs, points, seeds))
    # The adaptive step over the same length: fewer, longer steps where the field allows.
    for tolerance in args.tolerances:
        elapsed, ends, arcs, points = volviz_lines(v, spacing, seeds, args.steps, step, adaptive_tolerance=tolerance)
        rows.append((f"VolViz CPU, RK4 adaptive (tol {tolerance:g})", args.seeds, elapsed, ends, arcs, points, seeds))
    # The GPU pass (float32; llvmpipe on the CPU's cores here), the texture upload and read-back included.
    elapsed, ends, arcs, points = volviz_lines(v, spacing, seeds, args.steps, step, gpu=True)
    rows.append(("VolViz GPU, RK4 fixed step", args.seeds, elapsed, ends, arcs, points, seeds))
    tolerance = args.tolerances[0]
    elapsed, ends, arcs, points = volviz_lines(
        v, spacing, seeds, args.steps, step, adaptive_tolerance=tolerance, gpu=True
    )
    rows.append((f"VolViz GPU, RK4 adaptive (tol {tolerance:g})", args.seeds, elapsed, ends, arcs, points, seeds))
    elapsed, ends, arcs, points = vtk_lines(v, spacing, seeds, args.steps, step)
    rows.append(("VTK vtkStreamTracer, RK4 fixed step", args.seeds, elapsed, ends, arcs, points, seeds))
    few = seeds[: args.yt_seeds]
    try:
        elapsed, ends, arcs, points = yt_lines(v, spacing, few, args.steps, step)
        rows.append((f"yt Streamlines, RK4 ({args.yt_seeds} seeds)", args.yt_seeds, elapsed, ends, arcs, points, few))
    except Exception as err:  # yt's API across versions: say so, the others stand
        print(f"yt: {type(err).__name__}: {err}", file=sys.stderr)
    print(f"\n{args.size}^3 rotation, step {step:.3g} (half a voxel), {args.steps} steps, "
          f"{args.seeds} seeds (yt: {args.yt_seeds})\n")  # fmt: skip
    print("| tool | seeds | s | per 10^6 seed-steps (s) | points | orbit error, max (voxels) | "
          "end vs exact, max (voxels) | time vs VolViz fixed |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    base_rate = t_fixed / (args.seeds * args.steps)
    for name, count, elapsed, ends, arcs, points, used in rows:
        error = np.linalg.norm(ends - exact_end(used, arcs), axis=1)
        orbit = orbit_error(used, ends)
        rate = elapsed / (count * args.steps)
        print(f"| {name} | {count} | {elapsed:.2f} | {rate * 1e6:.3f} | {points} | {np.nanmax(orbit) / spacing:.2e} | "
              f"{np.nanmax(error) / spacing:.2e} | {rate / base_rate:.2f}x |")  # fmt: skip


if __name__ == "__main__":
    main()
