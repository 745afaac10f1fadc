"""The resampling passes by backend name: the GPU passes (started on first use)
or the NumPy references, handed to the bpy-free pipelines in ``core``."""

from __future__ import annotations

from ...core.defaults import BACKENDS
from ...core.errors import VolVizError
from ...core.particle_pipeline import cpu_resample
from ...core.scan_convert import scan_convert_cpu


def _check(backend: str) -> None:
    if backend not in BACKENDS:
        raise VolVizError(f"backend must be one of {BACKENDS}, got {backend!r}", element="backend")


def sph_pass(backend: str):
    """plan -> (done, total) steps returning (grids, report): the SPH deposit on ``backend``."""
    _check(backend)
    if backend == "cpu":
        return cpu_resample

    def gpu_resample(plan):
        from ...gpu_shaders.gpu_context import init_gpu
        from ...gpu_shaders.sph_deposit import resample_gpu_steps

        init_gpu()
        return resample_gpu_steps(plan)

    return gpu_resample


def fe_pass(backend: str):
    """plan -> (grids, active, report): the FE scan conversion on ``backend``."""
    _check(backend)
    if backend == "cpu":
        return scan_convert_cpu

    def gpu_scan(plan):
        from ...gpu_shaders.gpu_context import init_gpu
        from ...gpu_shaders.scan_convert import scan_convert_gpu

        init_gpu()
        return scan_convert_gpu(plan)

    return gpu_scan


def streamline_pass(backend: str, notes: list | None = None):
    """(field, seeds, settings) -> steps returning the lines: the GPU integrator, or the CPU
    reference where ``backend`` is cpu or the GPU's float32 cannot hold the settings
    (``gpu_shaders.streamlines.why_not_gpu``; the reason goes to ``notes``)."""
    from ...core.streamlines import trace_steps

    _check(backend)
    if backend == "cpu":
        return trace_steps

    def gpu_trace(field, seeds, settings):
        from ...gpu_shaders.gpu_context import init_gpu
        from ...gpu_shaders.streamlines import trace_gpu_steps, why_not_gpu

        reason = why_not_gpu(field, settings)
        if reason is not None:
            if notes is not None:
                notes.append(f"streamlines traced on the CPU: {reason}")
            return trace_steps(field, seeds, settings)
        init_gpu()
        return trace_gpu_steps(field, seeds, settings)

    return gpu_trace
