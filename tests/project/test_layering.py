"""The layers hold by themselves (docs/contributing.md, "Layers"):

* every module's imports, at the top and inside functions, go only down the table
  below (``cli`` over the Python library's verbs ``api`` and ``operators``, those over the
  add-on's interface ``addon/ui`` or its bridge ``addon/bridge``, over ``gpu_shaders`` and
  ``reference``, over ``core``), and no two modules import each other round a circle;
* ``core`` imports and runs with bpy, gpu and mitsuba blocked;
* every module in ``operators/`` defines an operator, and the root module only registers.
"""

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("core", "reference", "gpu_shaders", "addon", "operators", "api", "cli")
# Which of the extension's folders each folder may import (its own always).
ALLOWED = {
    "core": set(),
    "reference": {"core"},
    "gpu_shaders": {"core"},
    "addon.bridge": {"core", "reference", "gpu_shaders"},
    "addon.ui": {"core", "reference", "gpu_shaders", "addon.bridge"},
    "addon": set(),  # the package's own __init__ holds only its docstring
    "operators": {"core", "reference", "gpu_shaders", "addon.bridge", "addon.ui"},
    # The library's verbs: over the bridge (never the interface: a script has no panels).
    "api": {"core", "reference", "gpu_shaders", "addon.bridge"},
    "cli": {"core", "reference", "gpu_shaders", "addon.bridge", "addon.ui", "operators", "api"},
    "": set(PACKAGES) | {"addon.bridge", "addon.ui"},  # the root __init__.py registers everything
}
# The add-on's two halves are layers of their own: what the user sees and touches (ui) may
# import what builds and reads Blender data (bridge), never the reverse.
HALVES = ("addon.ui", "addon.bridge")
# Modules from outside that a folder may not import, at any depth.
FORBIDDEN_OUTSIDE = {
    "core": {"bpy", "bpy_extras", "gpu", "gpu_extras", "mathutils", "mitsuba", "drjit", "openvdb"},
    "reference": {"bpy", "bpy_extras", "gpu", "gpu_extras", "openvdb"},
    "gpu_shaders": {"bpy_extras", "mitsuba", "drjit", "openvdb"},
}


def _modules() -> dict:
    """Dotted name (relative to the extension) -> path, for every module of the extension."""
    found = {"": ROOT / "__init__.py"}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join(parts)] = path
    return found


MODULES = _modules()


def _imports(name: str, path: Path) -> tuple[set, set]:
    """(the extension's modules, outside top-level modules) that ``name`` imports anywhere."""
    inside, outside = set(), set()
    package = name.split(".") if name else []
    if path.name != "__init__.py":
        package = package[:-1]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            outside.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            outside.add(node.module.split(".")[0])
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - (node.level - 1)]
            target = ".".join(base + (node.module.split(".") if node.module else []))
            for alias in node.names:
                full = f"{target}.{alias.name}" if target else alias.name
                inside.add(full if full in MODULES else target)
    return inside, outside


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _folder(name: str) -> str:
    """The layer a module belongs to: its top folder, or the add-on's half."""
    for half in HALVES:
        if name == half or name.startswith(half + "."):
            return half
    return name.split(".")[0]


def test_every_import_goes_down_the_layers():
    wrong = [
        f"{name or '__init__'} imports {target}"
        for name, (inside, _) in GRAPH.items()
        for target in inside
        if _folder(target) != _folder(name) and _folder(target) not in ALLOWED[_folder(name)]
    ]
    assert not wrong, "\n".join(sorted(wrong))


def test_no_folder_imports_what_its_layer_must_not():
    wrong = [
        f"{name} imports {module}"
        for name, (_, outside) in GRAPH.items()
        for module in outside & FORBIDDEN_OUTSIDE.get(_folder(name), set())
    ]
    assert not wrong, "\n".join(sorted(wrong))


def _cycle() -> list | None:
    """One import circle among the extension's modules (imports inside functions too), or None."""
    edges = {name: {t for t in inside if t in MODULES and t != name} for name, (inside, _) in GRAPH.items()}
    # A package's __init__ is imported by its modules' imports; leave those edges out.
    edges = {n: {t for t in ts if not n.startswith(t + ".")} for n, ts in edges.items()}
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for target in sorted(edges[node]):
            if state.get(target) == "open":
                return stack[stack.index(target) :] + [target]
            if target not in state and (found := visit(target)):
                return found
        stack.pop()
        state[node] = "done"
        return None

    for node in sorted(edges):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_no_import_cycle():
    cycle = _cycle()
    assert cycle is None, " -> ".join(cycle)


def test_the_layering_checks_see_a_wrong_import_and_a_circle():
    # The checks can fail: a core module importing the add-on, and a circle, are found.
    GRAPH["core.volume"][0].add("addon.bridge.volume_object")
    GRAPH["addon.bridge.vdb_read"][0].add("addon.ui.panels")
    GRAPH["addon.bridge.volume_object"][0].add("addon.bridge.vdb_read")
    GRAPH["addon.bridge.vdb_read"][0].add("addon.bridge.volume_object")
    try:
        try:
            test_every_import_goes_down_the_layers()
        except AssertionError as err:
            assert "core.volume imports addon.bridge.volume_object" in str(err)
            assert "addon.bridge.vdb_read imports addon.ui.panels" in str(err)
        else:
            raise AssertionError("an upward import was not seen")
        assert _cycle() is not None
    finally:
        GRAPH["core.volume"][0].discard("addon.bridge.volume_object")
        GRAPH["addon.bridge.vdb_read"][0].discard("addon.ui.panels")
        GRAPH["addon.bridge.vdb_read"][0].discard("addon.bridge.volume_object")
        GRAPH["addon.bridge.volume_object"][0].discard("addon.bridge.vdb_read")


def test_every_operators_module_defines_an_operator():
    lacking = []
    for name, path in MODULES.items():
        if _folder(name) != "operators" or path.name == "__init__.py":
            continue
        tree = ast.parse(path.read_text())
        bases = {
            base.attr if isinstance(base, ast.Attribute) else getattr(base, "id", "")
            for node in tree.body
            if isinstance(node, ast.ClassDef)
            for base in node.bases
        }
        if "Operator" not in bases:
            lacking.append(name)
    assert not lacking, f"modules in operators/ without an operator: {lacking}"


PROBE = f"""
import importlib, importlib.util, pkgutil, sys
for blocked in ("bpy", "gpu", "gpu_extras", "mathutils", "mitsuba", "drjit", "openvdb"):
    sys.modules[blocked] = None  # any import of these now raises ImportError
spec = importlib.util.spec_from_file_location("volviz", {str(ROOT / "__init__.py")!r},
                                              submodule_search_locations=[{str(ROOT)!r}])
pkg = importlib.util.module_from_spec(spec); sys.modules["volviz"] = pkg; spec.loader.exec_module(pkg)
import volviz.core
names = [m.name for m in pkgutil.walk_packages(volviz.core.__path__, "volviz.core.")]
for name in names:
    importlib.import_module(name)
import volviz.reference.image_metrics
print("imported", len(names))
"""


def test_core_imports_without_bpy():
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout.split()[-1]) >= 40


def test_register_is_the_only_code_in_the_root_module():
    tree = ast.parse((ROOT / "__init__.py").read_text())
    top_level = [type(node).__name__ for node in tree.body if not isinstance(node, ast.Expr | ast.FunctionDef)]
    assert top_level in ([], ["Assign"]), top_level  # the docstring, functions and the CLI handle only
    assert "import bpy" not in (ROOT / "__init__.py").read_text().split("def register")[0]
