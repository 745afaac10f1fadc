"""Start the GPU module in background Blender and say what it runs on."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
from dataclasses import dataclass

from ..core.errors import VolVizError
from ..core.terminal import captured_output

# Shared libraries the headless OpenGL backend loads through EGL.
EGL_LIBRARIES = ("libEGL.so.1", "libGL.so.1", "libgbm.so.1")
# Mesa's option (driconf, read from the environment when the driver starts) to accept an
# ``#extension`` line after other code: Blender writes its own header before a shader's
# source, so the SPH deposit's float atomics (GL_NV_shader_atomic_float) need it.
# init_gpu sets it for background runs unless the user did.
MESA_MIDSHADER_OPTION = "allow_glsl_extension_directive_midshader"


@dataclass(frozen=True)
class GPUInfo:
    renderer: str
    vendor: str
    version: str
    backend: str

    def as_dict(self) -> dict:
        return {"renderer": self.renderer, "vendor": self.vendor, "version": self.version, "backend": self.backend}


def _missing_libraries() -> list[str]:
    missing = []
    for name in EGL_LIBRARIES:
        try:
            ctypes.CDLL(name)
        except OSError:
            missing.append(name)
    return missing


def _info() -> GPUInfo:
    import gpu

    return GPUInfo(
        gpu.platform.renderer_get(),
        gpu.platform.vendor_get(),
        gpu.platform.version_get(),
        gpu.platform.backend_type_get(),
    )


def init_gpu() -> GPUInfo:
    """Initialise ``gpu`` for background use (once) and describe the device.

    Raises VolVizError saying why when the GPU cannot start: missing EGL
    libraries (with the Debian packages that provide them), or the driver's
    own refusal.
    """
    import bpy
    import gpu

    try:
        return _info()
    except SystemError:
        pass  # not initialised yet
    if not bpy.app.background:
        return _info()
    missing = _missing_libraries()
    if missing:
        raise VolVizError(
            f"cannot start the GPU: {', '.join(missing)} not found "
            "(install Debian's libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1)",
            element="gpu",
        )
    os.environ.setdefault(MESA_MIDSHADER_OPTION, "true")
    with captured_output(streams=(2,)) as log:
        try:
            gpu.init()
            return _info()
        except Exception as err:  # the backend reports driver failures as several types
            log.seek(0)
            said = log.read().strip()
            raise VolVizError(
                f"cannot start the GPU: the driver refused ({type(err).__name__}: {err}); "
                "check that Mesa's EGL driver works (EGL_PLATFORM=surfaceless)"
                + (f"; the driver said: {said}" if said else ""),
                element="gpu",
            ) from err


def midshader_extensions_allowed() -> bool:
    """Whether a shader may enable an extension after Blender's header: Mesa only with
    MESA_MIDSHADER_OPTION true in the environment it started with (a Blender started
    without it would log a compile error for every try); other drivers are asked by
    compiling."""
    import gpu

    if "Mesa" not in gpu.platform.version_get():
        return True
    return os.environ.get(MESA_MIDSHADER_OPTION, "").lower() == "true"
