"""The GPU streamline pass (gpu_shaders/streamlines.py) against the CPU reference
(core/streamlines.py): the same lines, point for point within float32's reach, the same ends;
a rotation's circles keep their radius; a tolerance float32 cannot hold goes to the CPU."""

import numpy as np
import pytest

from tolerances import STREAMLINE_GPU_CIRCLE_RADIUS, STREAMLINE_GPU_VS_CPU_VOXELS


def _rotation(n=32):
    axis = np.linspace(0.0, 1.0, n)
    x, y, z = np.meshgrid(axis - 0.5, axis - 0.5, axis - 0.5, indexing="ij")
    return np.stack([-y, x, 0.2 * np.ones_like(z) * 0], axis=-1).astype(np.float32), 1.0 / (n - 1)


def _abc(n=32):
    axis = np.linspace(0.0, 2 * np.pi, n)
    x, y, z = np.meshgrid(axis, axis, axis, indexing="ij")
    v = np.stack([np.sin(z) + 0.5 * np.cos(y), 0.7 * np.sin(x) + np.cos(z), 0.5 * np.sin(y) + 0.7 * np.cos(x)], -1)
    return v.astype(np.float32), 2 * np.pi / (n - 1)


@pytest.mark.parametrize("make", [_rotation, _abc], ids=["rotation", "abc"])
@pytest.mark.parametrize("fixed", [True, False], ids=["fixed", "adaptive"])
def test_gpu_lines_equal_the_cpu_reference(addon, gpu_info, make, fixed):
    core, shaders = addon.core, addon.gpu_shaders
    data, h = make()
    field = core.vector_fields.VectorVolume(data, np.diag([h, h, h, 1.0]))
    extent = h * (data.shape[0] - 1)
    seeds = np.random.default_rng(3).uniform(0.3 * extent, 0.7 * extent, (300, 3))
    settings = core.streamlines.StreamlineSettings(
        tolerance=1e-5 * extent, step=0.5 * h, max_step=0.5 * h if fixed else 4 * h, fixed=fixed, max_steps=2000,
        max_length=60 * h,
    )  # fmt: skip
    cpu = core.streamlines.trace(field, seeds, settings)
    shaders.gpu_context.init_gpu()
    gpu = core.progress.run_steps(shaders.streamlines.trace_gpu_steps(field, seeds, settings))
    same = 0
    for a, b in zip(gpu, cpu, strict=True):
        if a.end != b.end:  # a line at the box's face may leave it a step apart
            continue
        same += 1
        if fixed:  # the same steps: point for point (the CPU may add a last step of float32's rounding)
            n = min(len(a.points), len(b.points))
            assert abs(len(a.points) - len(b.points)) <= 1
            assert np.abs(a.points[:n] - b.points[:n]).max() / h < STREAMLINE_GPU_VS_CPU_VOXELS
        elif a.end == "length":  # steps chosen apart (float32's error estimates): the ends of the same length
            assert np.abs(a.points[-1] - b.points[-1]).max() / h < STREAMLINE_GPU_VS_CPU_VOXELS
    assert same >= 0.95 * len(cpu)


def test_gpu_circles_keep_their_radius_as_the_reference_does(addon, gpu_info):
    """The drift is the scheme's (its tolerance), not float32's: the GPU's is the CPU's."""
    core, shaders = addon.core, addon.gpu_shaders
    data, h = _rotation()
    field = core.vector_fields.VectorVolume(data, np.diag([h, h, h, 1.0]))
    radius = np.linspace(0.05, 0.4, 8)
    seeds = np.stack([0.5 + radius, np.full(8, 0.5), np.full(8, 0.5)], axis=1)
    settings = core.streamlines.StreamlineSettings(
        tolerance=1e-6, step=0.5 * h, max_step=4 * h, max_length=3 * 2 * np.pi * 0.4, max_steps=5000
    )
    shaders.gpu_context.init_gpu()
    lines = core.progress.run_steps(shaders.streamlines.trace_gpu_steps(field, seeds, settings))
    reference = core.streamlines.trace(field, seeds, settings)

    def drift(line, r):
        return np.abs(np.hypot(line.points[:, 0] - 0.5, line.points[:, 1] - 0.5) / r - 1).max()

    for r, line, cpu in zip(radius, lines, reference, strict=True):
        assert drift(line, r) < 1.1 * drift(cpu, r) + STREAMLINE_GPU_CIRCLE_RADIUS


def test_a_tolerance_below_float32_goes_to_the_cpu(addon, gpu_info):
    core, bridge = addon.core, addon.addon.bridge
    data, h = _rotation(8)
    field = core.vector_fields.VectorVolume(data, np.diag([h, h, h, 1.0]))
    notes = []
    trace_steps = bridge.resample_passes.streamline_pass("gpu", notes)
    settings = core.streamlines.StreamlineSettings(tolerance=1e-12, step=0.5 * h, max_steps=10)
    lines = core.progress.run_steps(trace_steps(field, [[0.7, 0.5, 0.5]], settings))
    assert "traced on the CPU: tolerance 1e-12 below float32" in notes[0]
    reference = core.streamlines.trace(field, [[0.7, 0.5, 0.5]], settings)
    np.testing.assert_array_equal(lines[0].points, reference[0].points)
