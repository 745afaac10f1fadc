"""VolViz as a Python library: ``import volviz``, then one verb a job.

    vol = volviz.read("scan.nii.gz")               # bpy-free: every reader VolViz has
    img = volviz.preview(vol, mode="mip")          # the GPU preview: a linear float Image
    scene = volviz.Scene(vol); scene.save("scan.blend")
    frame = scene.render("cycles", spp=16)         # F12 as the saved scene renders it
    report = scene.check()                         # Cycles against Mitsuba within noise

The names below are the package's (``volviz.read``), imported on first use: neither
``import volviz`` nor registering the extension imports them, and the bpy-free verbs never
start Blender. ``api.session`` holds the one Blender session of the others."""

from __future__ import annotations

import importlib

# Public name -> the module (of this package, or core's) that defines it.
PUBLIC = {
    "read": "api.verbs",
    "read_all": "api.verbs",
    "from_array": "api.verbs",
    "tf": "api.verbs",
    "preview": "api.verbs",
    "resample_sph": "api.verbs",
    "resample_fe": "api.verbs",
    "bake": "api.verbs",
    "vectors": "api.vectors",
    "streamlines": "api.vectors",
    "probe": "api.vectors",
    "profile": "api.vectors",
    "VectorVolume": "core.vector_fields",
    "Streamline": "core.streamlines",
    "Scene": "api.scene",
    "Image": "api.image",
    "Resampled": "api.resampled",
    "Volume": "core.volume",
    "Particles": "core.particles",
    "TransferFunction": "core.transfer_function",
    "Camera": "core.camera",
    "Shading": "core.lighting",
    "Light": "core.lighting",
    "Lights": "core.lighting",
    "VolVizError": "core.errors",
    "ReadError": "core.errors",
    "MemoryLimit": "core.errors",
    "OptionError": "core.errors",
    "SessionError": "core.errors",
}


def version() -> str:
    """The extension's version, from blender_manifest.toml (its one statement)."""
    import tomllib
    from pathlib import Path

    manifest = Path(__file__).resolve().parents[1] / "blender_manifest.toml"
    return tomllib.loads(manifest.read_text())["version"]


def public_attribute(package: str, name: str):
    """``package``'s public ``name`` (``volviz.read``), imported on first use."""
    if name == "__version__":
        return version()
    if name not in PUBLIC:
        raise AttributeError(f"module {package!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{package}.{PUBLIC[name]}"), name)
