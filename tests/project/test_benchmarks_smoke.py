"""Every benchmark runs: each script of benchmarks/ as a user starts it, with ``--smoke`` (a
tiny size), exits 0 and prints its markdown table with VolViz's row and, where the peer's
package (vtk, sarracen, mitsuba) is importable, the peer's row. No timing is asserted:
the numbers of a smoke run mean nothing.

The runs are subprocesses, two at a time (this machine's cores; a run is mostly one
Blender start and single-threaded), started together when the first test of this file
needs one; each test waits for its own. Each run has its own Blender user folder and
output folder under the test's temporary folder.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BENCHMARKS = ROOT / "benchmarks"
# Modules of benchmarks/ that are not benchmarks: the shared harness, the peers' processes
# and helpers the benchmarks import or start (each runs inside a benchmark's smoke run).
HELPERS = {
    "harness",
    "fe_slices_variant",
    "peak_memory",
    "sarracen_peer",
    "sph_reference",
    "vtk_fe_peer",
    "vtk_first_frame_peer",
    "vtk_peer",
    "vtk_playback_peer",
    "library_peers",
}
WORKERS = 2
TIMEOUT_S = 600

pytestmark = [pytest.mark.slow, pytest.mark.blender, pytest.mark.gpu]

NUMBER = r"[-+]?[0-9][0-9.,e+-]*"  # a formatted number (not nan, not "-")


@dataclass(frozen=True)
class Smoke:
    """What a benchmark's smoke run must print: lines matching each of ``ours`` (VolViz's
    rows), and each of ``peers``' patterns where its module is importable."""

    ours: tuple[str, ...]
    peers: tuple[tuple[str, str], ...] = ()
    out_option: str | None = "--out"  # where its files go (in the test's folder)


SMOKES = {
    "preview_benchmark": Smoke(
        ours=(rf"^\| VolViz \(gpu module\) \| composite \| 2 spv, skipping \+ early termination \| {NUMBER} \|",),
        peers=(
            (
                "vtk",
                rf"^\| VTK vtkFixedPointVolumeRayCastMapper \(CPU\) \| composite \| sample [^|]+ \| {NUMBER} \|",
            ),
            (
                "vtk",
                rf"^\| VTK vtkGPUVolumeRayCastMapper \(llvmpipe\) \| composite \| sample distance [^|]+ \| {NUMBER} \|",
            ),
        ),
    ),
    "lighting_benchmark": Smoke(
        ours=(rf"^\| VolViz \(gpu module\) \| lit \| sun \+ world, shadow 64, cached, 2 spv \| {NUMBER} \|",),
        peers=(
            ("vtk", rf"^\| VTK vtkFixedPointVolumeRayCastMapper \(CPU\) \| shaded \| ShadeOn, [^|]+ \| {NUMBER} \|"),
        ),
    ),
    "texture_benchmark": Smoke(
        ours=(r"^\| Float \(32-bit\) \| 4 \|", rf"^\| Normalised 8-bit \| 1 \|( [^|]+ \|){{6}} {NUMBER} / "),
        out_option=None,
    ),
    "sparse_benchmark": Smoke(
        ours=(rf"^\| VolViz brick atlas \| 128\^3, [^|]+ \|( {NUMBER} \|){{6}}", r"^\| VolViz brick atlas \| 256\^3"),
        peers=(
            ("vtk", rf"^\| VTK vtkGPUVolumeRayCastMapper \(dense\) \| 128\^3, [^|]+ \|( [^|]+ \|){{3}} {NUMBER} \|"),
        ),
    ),
    "fe_benchmark": Smoke(
        ours=(
            rf"^\| VolViz GPU \(compute, owner \+ value passes\) \| 216 \| {NUMBER} \|",
            rf"^\| VolViz GPU \(slices as render targets, depth test; not used\) \| 216 \| {NUMBER} \|",
            rf"^\| VolViz CPU reference \| 216 \| {NUMBER} \|",
        ),
        peers=(("vtk", rf"^\| VTK {NUMBER} vtkProbeFilter, 2 threads \| 216 \| {NUMBER} \|"),),
    ),
    "sph_benchmark": Smoke(
        ours=(
            rf"^\| VolViz GPU, default [^|]+ \| 16\^3 \| {NUMBER} \|",
            rf"^\| VolViz CPU reference, default \| 16\^3 \| {NUMBER} \|",
        ),
        peers=(("sarracen", rf"^\| Sarracen {NUMBER}, normalize=False, 2 threads \| 16\^3 \| {NUMBER} \|"),),
    ),
    "playback_benchmark": Smoke(
        ours=(rf"^\| 16\^3 \| long movie from the playback cache, 2 spv \| {NUMBER} \|",),
        # VTK's are the first table's last three columns (nan where it is not installed).
        peers=(("vtk", rf"^\| 16\^3 \|( {NUMBER} \|){{9}}$"),),
    ),
    "reference_benchmark": Smoke(
        ours=(rf"^\| environment \| cycles \| {NUMBER} \| {NUMBER} \|",),
        peers=(("mitsuba", rf"^\| environment \| mitsuba \| {NUMBER} \| {NUMBER} \|"),),
    ),
    "check_power": Smoke(
        # VolViz's check beside the usual test of the image means (scipy's t, always there).
        ours=(rf"^\| 1 \| 3 \| {NUMBER} % \| {NUMBER} % \|( {NUMBER} / {NUMBER} \|){{5}}$",),
        out_option=None,
    ),
    "engines_benchmark": Smoke(
        ours=(
            rf"^\| VolViz engine \| 2 samples/voxel \| {NUMBER} \| {NUMBER} \|",
            rf"^\| Cycles \| 1 spp \| {NUMBER} \|",
            rf"^\| Cycles, ray-marched \(Draft, Preview\) \| 1 spp \| {NUMBER} \|",
            rf"^\| EEVEE \| 1 samples \| {NUMBER} \|",
        ),
        peers=(("vtk", rf"^\| VTK \(fixed-point ray cast, [^|]+ \| composite \| +\| {NUMBER} \|"),),
        out_option="--images",
    ),
    "first_frame_benchmark": Smoke(
        ours=(
            rf"^\| render --engine preview \| {NUMBER} \|",
            rf"^\| in an open Blender: import \+ first preview frame \| {NUMBER} \|",
        ),
        peers=(("vtk", rf"^\| VTK \| {NUMBER} \|"),),
        out_option=None,
    ),
    "library_benchmark": Smoke(
        ours=(
            rf"^\| volviz preview \| {NUMBER} \| {NUMBER} \| {NUMBER} \| {NUMBER} \|",
            rf"^\| volviz cycles \| {NUMBER} \|",
            rf"^\| ./volviz --help \| {NUMBER} \|",
            rf"^\| ./volviz info grid.npy \(no Blender\) \| {NUMBER} \|",
        ),
        peers=(
            ("vtk", rf"^\| vtk \| {NUMBER} \| {NUMBER} \|"),
            ("pyvista", rf"^\| pyvista \| {NUMBER} \| {NUMBER} \|"),
            ("yt", rf"^\| yt \| {NUMBER} \| {NUMBER} \|"),
        ),
        out_option=None,
    ),
    "streamline_benchmark": Smoke(
        ours=(
            rf"^\| VolViz CPU, RK4 fixed step \| 20 \| {NUMBER} \|",
            rf"^\| VolViz GPU, RK4 adaptive \(tol 1e-06\) \| 20 \| {NUMBER} \|",
        ),
        peers=(
            ("vtk", rf"^\| VTK vtkStreamTracer, RK4 fixed step \| 20 \| {NUMBER} \|"),
            ("yt", rf"^\| yt Streamlines, RK4 \(5 seeds\) \| 5 \| {NUMBER} \|"),
        ),
        out_option=None,
    ),
    "out_of_core_benchmark": Smoke(
        ours=(
            rf"^\| VolViz GPU, out of core \(16M budget\) \| 20,000 \| 24\^3 \| {NUMBER} \| {NUMBER} \|",
            rf"^\| VolViz CPU, out of core, Dask \(2 workers\) \| 20,000 \| 24\^3 \| {NUMBER} \|",
        ),
        peers=(("sarracen", rf"^\| Sarracen sph_interpolate \(2 threads\) \| 20,000 \| 24\^3 \| {NUMBER} \|"),),
    ),
    "scaling": Smoke(
        ours=(
            rf"^\| fe \| fe \| 216 \| {NUMBER} / ",
            rf"^\| bake \| bake \| 2 \| {NUMBER} / ",
            r"^\| sph \| 4096\^3 \| grid: .* more than the limit",
        ),
        peers=(
            ("vtk", rf"^\| preview \| 32\^2 image \| 16\^3 [^|]+ \| [^|]+ \| {NUMBER} \| {NUMBER} \| {NUMBER} \|"),
            ("vtk", rf"^\| fe \| fe \| 216 \| [^|]+ \| {NUMBER} \| {NUMBER} \| {NUMBER} \|"),
            ("sarracen", rf"^\| sph \| particles at 16\^3 \| 2,000 \| [^|]+ \| {NUMBER} \| {NUMBER} \| {NUMBER} \|"),
        ),
    ),
}
# Slowest first, so that the two workers finish together.
ORDER = [
    "scaling",
    "first_frame_benchmark",
    "library_benchmark",
    "engines_benchmark",
    "check_power",
    "reference_benchmark",
    "sph_benchmark",
    "playback_benchmark",
    "preview_benchmark",
    "sparse_benchmark",
    "lighting_benchmark",
    "texture_benchmark",
    "fe_benchmark",
    "streamline_benchmark",
    "out_of_core_benchmark",
]
MARKS = {"engines_benchmark": [pytest.mark.cycles], "first_frame_benchmark": [pytest.mark.cycles]}
MARKS |= {"library_benchmark": [pytest.mark.cycles]}
MARKS |= {"check_power": [pytest.mark.cycles], "reference_benchmark": [pytest.mark.cycles, pytest.mark.mitsuba]}


@dataclass
class Run:
    command: list
    returncode: int
    stdout: str
    stderr: str
    seconds: float


def _run(name: str, folder: Path) -> Run:
    folder.mkdir(parents=True, exist_ok=True)
    command = [sys.executable, str(BENCHMARKS / f"{name}.py"), "--smoke"]
    if SMOKES[name].out_option:
        command += [SMOKES[name].out_option, str(folder / "out")]
    env = dict(os.environ, VOLVIZ_BLENDER_HOME=str(folder / "blender-home"))
    start = time.perf_counter()
    try:
        done = subprocess.run(command, cwd=folder, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired as err:
        return Run(command, -1, err.stdout or "", f"timed out after {TIMEOUT_S} s\n{err.stderr or ''}", TIMEOUT_S)
    return Run(command, done.returncode, done.stdout, done.stderr, time.perf_counter() - start)


@pytest.fixture(scope="module")
def smoke_runs(request, extension_zip, tmp_path_factory):
    """{benchmark: Future of its Run}: the smoke runs of this file's selected tests, started
    together (the extension built once first, so no run rebuilds it beside another)."""
    selected = {
        item.callspec.params["name"]
        for item in request.session.items
        if item.module is request.module and hasattr(item, "callspec") and "name" in item.callspec.params
    }
    folder = tmp_path_factory.mktemp("benchmark-smoke")
    with ThreadPoolExecutor(max_workers=WORKERS) as pool:
        yield {name: pool.submit(_run, name, folder / name) for name in ORDER if name in selected}


def test_every_benchmark_has_a_smoke_run():
    scripts = {path.stem for path in BENCHMARKS.glob("*.py")} - HELPERS
    assert scripts == set(SMOKES), "each benchmark needs an entry in SMOKES (and a --smoke option)"
    assert set(ORDER) == set(SMOKES)


@pytest.mark.parametrize("name", [pytest.param(name, marks=MARKS.get(name, [])) for name in ORDER])
def test_benchmark_smoke_run_prints_its_table(name, smoke_runs, record_property):
    run = smoke_runs[name].result()
    record_property("run_seconds", round(run.seconds, 1))  # the run's own (the test's waits for it)
    print(f"{name}: {run.seconds:.0f} s")
    shown = (
        f"{' '.join(run.command)} ({run.seconds:.0f} s)\nstdout:\n{run.stdout[-4000:]}\nstderr:\n{run.stderr[-4000:]}"
    )
    assert run.returncode == 0, f"exit {run.returncode}: {shown}"
    lines = run.stdout.splitlines()
    assert any(re.fullmatch(r"\|(---\|)+", line) for line in lines), f"no markdown table: {shown}"
    smoke = SMOKES[name]
    wanted = list(smoke.ours) + [row for module, row in smoke.peers if importlib.util.find_spec(module)]
    missing = [row for row in wanted if not any(re.search(row, line) for line in lines)]
    assert not missing, f"no row matching {missing}: {shown}"
