"""Shared fixtures.

* ``volviz`` (core): the source tree imported as package ``volviz``, for the
  bpy-free core tests; importing it never imports bpy.
* ``addon``: the built zip installed into a temporary Blender user folder
  (HOME points there before bpy is imported) and enabled: the installed
  ``bl_ext.user_default.volviz`` that a user's Blender runs.
* ``gpu_info``: the headless GPU, started once through the add-on's own
  ``init_gpu``.
* ``scene``: a fresh empty scene per test.
"""

from __future__ import annotations

import importlib
import importlib.util
import pkgutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent
# The tests' folders mirror the layers (core, gpu, bridge, ui, cli, journeys, project); the
# helpers beside this file (tolerances, fe_meshes, ...), scripts/ and every folder's test
# modules (some share their file writers by module name) import as top-level modules.
sys.path.insert(0, str(ROOT / "scripts"))
for _folder in sorted(p for p in HERE.iterdir() if p.is_dir() and any(p.glob("test_*.py"))):
    sys.path.insert(0, str(_folder))
sys.path.insert(0, str(HERE))


def _load_source_package():
    if "volviz" in sys.modules:
        return sys.modules["volviz"]
    spec = importlib.util.spec_from_file_location(
        "volviz", ROOT / "__init__.py", submodule_search_locations=[str(ROOT)]
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules["volviz"] = module
    spec.loader.exec_module(module)
    return module


_load_source_package()


@pytest.fixture(scope="session", autouse=True)
def volviz_cache_dir(tmp_path_factory):
    """VolViz's own caches (the brick cache) in the session's folder, for this process and
    the command lines it starts, never in the user's home."""
    import os

    folder = tmp_path_factory.mktemp("volviz-cache")
    os.environ["VOLVIZ_CACHE_DIR"] = str(folder)
    return folder


def pytest_collection_modifyitems(items):
    for item in items:
        if "blender" in item.fixturenames or "addon" in item.fixturenames:
            item.add_marker(pytest.mark.blender)


@pytest.fixture(scope="session")
def extension_zip():
    import build_extension

    return build_extension.build()


@pytest.fixture(scope="session")
def blender_home(tmp_path_factory):
    return tmp_path_factory.mktemp("blender-home")


@pytest.fixture(scope="session")
def addon(extension_zip, blender_home):
    import blender_session

    module = blender_session.open_session(blender_home, extension_zip)
    # Import every installed submodule so tests can reach them as attributes.
    for info in pkgutil.walk_packages(module.__path__, module.__name__ + "."):
        importlib.import_module(info.name)
    return module


@pytest.fixture(scope="session")
def gpu_info(addon):
    return addon.gpu_shaders.gpu_context.init_gpu()


@pytest.fixture
def scene(addon):
    return addon.addon.bridge.scene_setup.reset_to_empty_scene()


@pytest.fixture(scope="module")
def volviz(tmp_path_factory):
    """Run ./volviz as a user would (a subprocess through the installed extension), in an
    isolated Blender user folder; returns the CompletedProcess (status checked)."""
    import os
    import subprocess

    home = tmp_path_factory.mktemp("cli-home")

    def run(*args, expect=0):
        env = dict(os.environ, VOLVIZ_BLENDER_HOME=str(home))
        done = subprocess.run(
            [str(ROOT / "volviz"), *map(str, args)], capture_output=True, text=True, env=env, timeout=600
        )
        assert done.returncode == expect, done.stdout[-2000:] + done.stderr[-4000:]
        return done

    return run


@pytest.fixture
def volume_obj(addon, scene, tmp_path):
    """A small VolViz volume imported through the operator (values 0..2, 6 x 5 x 4), active."""
    import bpy
    import numpy as np

    np.save(tmp_path / "g.npy", np.linspace(0, 2, 6 * 5 * 4).reshape(6, 5, 4))
    assert bpy.ops.volviz.import_grid(filepath=str(tmp_path / "g.npy")) == {"FINISHED"}
    return bpy.context.active_object
