"""Build the VolViz extension zip the way Blender's own tooling does.

1. Fetch the wheels that blender_manifest.toml lists (exact file names, so
   exact versions and platforms) into wheels/ when they are missing.
2. Validate the manifest and build the zip with Blender's ``blender_ext.py``
   (the code behind ``blender -c extension build``), honouring the
   manifest's ``paths_exclude_pattern``.
The zip is rebuilt only when an input file changed. Prints the zip's path.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Blender 5.2's Python and the platform the bundled wheels are for.
TARGET_PYTHON = "3.13"
TARGET_PLATFORM = "manylinux_2_28_x86_64"
BUILD = ROOT / "build"
# Folders that are never part of the extension (see the manifest's excludes).
NOT_INPUTS = {
    ".git",
    ".venv",
    "build",
    "out",
    "tests",
    "scripts",
    ".ci",
    "__pycache__",
    ".pytest_cache",
    ".ruff_cache",
    "benchmarks",
    "docs",
}


def blender_ext_script() -> Path:
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("build: bpy is not installed in this Python (run scripts/setup_env.sh)")
    base = Path(list(spec.submodule_search_locations)[0])
    found = sorted(base.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not found:
        raise SystemExit(f"build: blender_ext.py not found under {base}")
    return found[-1]


def manifest() -> dict:
    return tomllib.loads((ROOT / "blender_manifest.toml").read_text())


def fetch_wheels(wheels: list[str]) -> None:
    for rel in wheels:
        path = ROOT / rel
        if path.is_file():
            continue
        # name-version-pythontag-abitag-platformtag.whl (PEP 427). Ask pip for
        # Blender's interpreter; pure wheels (py3-none-any) match it too.
        name, version, _py_tag, _abi_tag, platform_tag = path.name[:-4].split("-")
        platforms = [TARGET_PLATFORM] if platform_tag == "any" else platform_tag.split(".")
        cmd = [
            sys.executable,
            "-m",
            "pip",
            "download",
            "--quiet",
            "--no-deps",
            "--only-binary=:all:",
            f"{name}=={version}",
            "--dest",
            str(path.parent),
            "--implementation",
            "cp",
            "--python-version",
            TARGET_PYTHON,
            "--abi",
            f"cp{TARGET_PYTHON.replace('.', '')}",
        ]
        for platform in platforms:
            cmd += ["--platform", platform]
        print(f"build: fetching {path.name}", file=sys.stderr)
        subprocess.run(cmd, check=True)
        if not path.is_file():
            raise SystemExit(f"build: pip did not produce {path.name}; check the name in blender_manifest.toml")


def input_files() -> list[Path]:
    """The files the zip is built from: the tree without NOT_INPUTS folders, which are
    pruned, not walked (.venv alone holds tens of thousands of files)."""
    files = []
    for folder, subfolders, names in os.walk(ROOT):
        subfolders[:] = sorted(d for d in subfolders if d not in NOT_INPUTS)
        files += [Path(folder) / name for name in names]
    return sorted(files)


def inputs_digest() -> str:
    digest = hashlib.sha256()
    for path in input_files():
        stat = path.stat()
        digest.update(f"{path.relative_to(ROOT)}:{stat.st_size}:{stat.st_mtime_ns}\n".encode())
    return digest.hexdigest()


def _run_blender_ext(script: str, *args: str) -> None:
    done = subprocess.run([sys.executable, script, *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"build: blender_ext {args[0]} failed:\n{done.stdout}{done.stderr}")


def build() -> Path:
    meta = manifest()
    fetch_wheels(meta.get("wheels", []))
    zip_path = BUILD / f"{meta['id']}-{meta['version']}.zip"
    stamp = BUILD / f"{zip_path.name}.inputs"
    digest = inputs_digest()
    if zip_path.is_file() and stamp.is_file() and stamp.read_text() == digest:
        return zip_path
    BUILD.mkdir(exist_ok=True)
    script = str(blender_ext_script())
    _run_blender_ext(script, "validate", str(ROOT))
    zip_path.unlink(missing_ok=True)
    _run_blender_ext(script, "build", "--source-dir", str(ROOT), "--output-filepath", str(zip_path))
    stamp.write_text(digest)
    return zip_path


if __name__ == "__main__":
    print(build())
