"""``pip install .``: the source tree as the package ``volviz`` (the folder may have any name),
its Python packages found, with the files the extension's build and the shaders read. The
project's metadata and dependencies are pyproject.toml's."""

from pathlib import Path

from setuptools import setup

ROOT = Path(__file__).resolve().parent
# The extension's own packages (tests, benchmarks and docs are not installed).
FOLDERS = ("addon", "api", "cli", "core", "gpu_shaders", "operators", "reference")

packages = ["volviz"] + sorted(
    "volviz." + ".".join(init.parent.relative_to(ROOT).parts)
    for folder in FOLDERS
    for init in (ROOT / folder).rglob("__init__.py")
)

setup(
    package_dir={"volviz": "."},
    packages=packages,
    package_data={
        **{p: ["*.glsl", "*.json", "data/*", "README.md"] for p in packages},
        # The extension's own build (api.session builds and installs it on first need).
        "volviz": ["blender_manifest.toml", "README.md", "scripts/*.py", "scripts/*.sh"],
    },
    include_package_data=False,
)
