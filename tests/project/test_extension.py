"""The built zip installs like a user's, registers and unregisters cleanly, and its wheels import."""

import json
import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MODULE = "bl_ext.user_default.volviz"
OPERATORS = ("VOLVIZ_OT_import_grid", "VOLVIZ_OT_render_preview", "VOLVIZ_OT_reference_check", "VOLVIZ_OT_tf_load")
PANELS = ("VOLVIZ_PT_volume", "VOLVIZ_PT_volume_data")


def test_zip_holds_the_extension_and_its_wheels_only(extension_zip):
    names = set(zipfile.ZipFile(extension_zip).namelist())
    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    assert {"blender_manifest.toml", "__init__.py", "gpu_shaders/raymarch_frag.glsl"} <= names
    assert {w.removeprefix("./") for w in manifest["wheels"]} <= names
    assert not [n for n in names if n.startswith(("tests/", "scripts/", ".ci/", "build/", ".venv/", "out/"))]
    assert manifest["id"] == "volviz" and manifest["blender_version_min"] == "5.2.0"
    assert "files" in manifest["permissions"]


def _registered():
    import bpy

    return {
        "operators": all(hasattr(bpy.types, name) for name in OPERATORS),
        "panels": all(hasattr(bpy.types, name) for name in PANELS),
        "properties": hasattr(bpy.types.Object, "volviz"),
        "enabled": MODULE in bpy.context.preferences.addons,
    }


def test_enable_disable_enable(addon):
    import bpy

    assert all(_registered().values()), _registered()
    assert bpy.ops.volviz.import_grid.idname() == "VOLVIZ_OT_import_grid"
    bpy.ops.preferences.addon_disable(module=MODULE)
    assert not any(_registered().values()), _registered()
    bpy.ops.preferences.addon_enable(module=MODULE)
    assert all(_registered().values()), _registered()


def test_the_installed_code_is_the_one_that_runs(addon, blender_home):
    assert Path(addon.__file__).resolve().is_relative_to(Path(blender_home).resolve())


# Wheel name -> import name of the runtime dependencies the readers use.
BUNDLED_IMPORTS = {
    "scipy": "scipy",
    "pynrrd": "nrrd",
    "nibabel": "nibabel",
    "tifffile": "tifffile",
    "pydicom": "pydicom",
    "pillow": "PIL",
}


def test_bundled_wheels_import_from_the_installed_extension(addon, blender_home):
    # A fresh process, so the venv's own copies (used by the core tests) are not already imported.
    probe = (
        "import bpy, importlib, json; "
        f"names = {list(BUNDLED_IMPORTS.values())!r}; "
        "print(bpy.utils.user_resource('EXTENSIONS', path='.local')); "
        "print(json.dumps({n: importlib.import_module(n).__file__ for n in names}))"
    )
    env = dict(os.environ, HOME=str(blender_home))
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    local, line = done.stdout.strip().splitlines()[-2:]
    wheels = "".join(tomllib.loads((ROOT / "blender_manifest.toml").read_text())["wheels"])
    for wheel_name, path in zip(BUNDLED_IMPORTS, json.loads(line).values(), strict=True):
        assert f"/{wheel_name}-" in wheels, f"{wheel_name} is not in the manifest"
        assert Path(path).resolve().is_relative_to(Path(local).resolve()), f"{wheel_name} came from {path}"


def test_the_command_line_is_registered(addon):
    assert addon._cli_handle is not None
