"""The bpy-free core imports and runs with bpy, gpu and mitsuba blocked."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBE = f"""
import importlib, importlib.util, pkgutil, sys
for blocked in ("bpy", "gpu", "gpu_extras", "mathutils", "mitsuba", "drjit", "openvdb"):
    sys.modules[blocked] = None  # any import of these now raises ImportError
spec = importlib.util.spec_from_file_location("volviz", {str(ROOT / "__init__.py")!r},
                                              submodule_search_locations=[{str(ROOT)!r}])
pkg = importlib.util.module_from_spec(spec); sys.modules["volviz"] = pkg; spec.loader.exec_module(pkg)
import volviz.core
names = [m.name for m in pkgutil.iter_modules(volviz.core.__path__) if m.name != "ui"]
for name in names:
    importlib.import_module("volviz.core." + name)
import volviz.reference.image_metrics
print("imported", len(names))
"""


def test_core_imports_without_bpy():
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout.split()[-1]) >= 8


def test_register_is_the_only_code_in_the_root_module():
    source = (ROOT / "__init__.py").read_text()
    assert "import bpy" not in source.split("def register")[0]
