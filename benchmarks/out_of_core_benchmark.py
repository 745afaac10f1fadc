"""SPH snapshots past memory: the out-of-core deposit against the in-memory one and Sarracen.

    .venv/bin/python benchmarks/out_of_core_benchmark.py [--counts 1e6 1e7 1e8] [--grid 256]
        [--budget 2G] [--sarracen-max 3e7] [--dask-count 1e6] [--dask-budget 256M] [--out out/bench-ooc]

Input: a SWIFT-like HDF5 snapshot per count (``Coordinates`` float64, ``SmoothingLengths``
and ``Masses`` float32, chunks of 2^20 rows), written a block at a time: eight Gaussian
clumps and a 20 % uniform background in the unit box, each particle's h from the model's
own density (h = 1.2 (m / rho)^(1/3), some 58 neighbours of the cubic spline's support), so
that 10^8 particles are made without a neighbour search; the same particles as an .npz for
Sarracen. Every point runs in a fresh process (``--point``): time (minimum of --repeats after
an untimed run; one run from 3x10^7 particles), peak memory (the process's VmHWM above its
start-up: bpy, the add-on and the GPU) and, for VolViz out of core, the largest difference
from the in-memory field where that ran. Sarracen runs on the .npz in its own process up to
--sarracen-max particles (it holds every particle and the grid, float64). The Dask rows
deposit the tiles with the CPU pass, on a local cluster of 2 workers and in one process
(the GPU pass does not start in a Dask worker's thread).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import harness
import numpy as np
from scaling import _peak_bytes, _reset_peak, run_peer

HERE = Path(__file__).resolve().parent
MIB = 2**20
BLOCK = 1 << 23  # particles generated and written at a time
SEED = 7
SMOKE = {"counts": [20_000], "grid": 24, "budget": "16M", "sarracen_max": 20_000, "dask_count": 20_000,
         "dask_budget": "16M", "repeats": 0}  # fmt: skip


def count_arg(text: str) -> int:
    return int(float(text))


# --- the input ---------------------------------------------------------------------------


def _clumps(rng):
    return rng.uniform(0.2, 0.8, (8, 3)), rng.uniform(0.03, 0.08, 8)


def _model_density(pos, centres, widths, count):
    """The clumps' and the background's number density at ``pos`` (particles per unit volume)."""
    clumped = 0.8 * count / 8
    rho = np.full(len(pos), 0.2 * count)
    for c, w in zip(centres, widths, strict=True):
        r2 = np.sum((pos - c) ** 2, axis=1)
        rho += clumped / ((2 * np.pi) ** 1.5 * w**3) * np.exp(-0.5 * r2 / w**2)
    return rho


def snapshot(out: Path, count: int, with_npz: bool) -> Path:
    """The HDF5 snapshot of ``count`` particles (and its .npz for Sarracen), made once."""
    import h5py

    path = out / f"clumps_{count}.hdf5"
    npz = out / f"clumps_{count}.npz"
    if path.is_file() and (npz.is_file() or not with_npz):
        return path
    rng = np.random.default_rng(SEED)
    centres, widths = _clumps(rng)
    tmp = path.with_suffix(".tmp")
    parts = []
    with h5py.File(tmp, "w") as f:
        f.create_group("Header").attrs["NumPart_ThisFile"] = np.array([count, 0, 0, 0, 0, 0], dtype=np.int64)
        g = f.create_group("PartType0")
        chunk = min(count, 1 << 20)
        coords = g.create_dataset("Coordinates", (count, 3), dtype=np.float64, chunks=(chunk, 3))
        hs = g.create_dataset("SmoothingLengths", (count,), dtype=np.float32, chunks=(chunk,))
        ms = g.create_dataset("Masses", (count,), dtype=np.float32, chunks=(chunk,))
        for start in range(0, count, BLOCK):
            n = min(BLOCK, count - start)
            block = np.random.default_rng([SEED, start])
            background = block.random(n) < 0.2
            which = block.integers(0, 8, n)
            pos = centres[which] + block.normal(size=(n, 3)) * widths[which, None]
            pos[background] = block.uniform(0, 1, (int(background.sum()), 3))
            np.clip(pos, 0.0, 1.0, out=pos)
            h = 1.2 * (1.0 / _model_density(pos, centres, widths, count)) ** (1 / 3)
            coords[start : start + n] = pos
            hs[start : start + n] = h
            ms[start : start + n] = 1.0 / count
            if with_npz:
                parts.append((pos, h.astype(np.float32).astype(np.float64)))
    tmp.replace(path)
    if with_npz:
        pos = np.concatenate([p for p, _ in parts])
        h = np.concatenate([h for _, h in parts])
        np.savez(npz, pos=pos, h=h, m=np.full(count, np.float32(1.0 / count), dtype=np.float64))
    return path


# --- the points (each in its own process) --------------------------------------------------


def _grid(core, path, n):
    """The grid every row shares: the unit box's supports, cubic, ``n`` a side."""
    return core.sph_grid.make_grid((-0.05,) * 3, (1.05,) * 3, resolution=n, dense=False)


def _in_memory(addon, spec):
    core = addon.core
    source = core.particle_pipeline.ParticleSource(spec["input"])
    grid = _grid(core, spec["input"], spec["grid"])
    backend = addon.addon.bridge.resample_passes.sph_pass(spec["backend"])

    def work():
        return core.progress.run_steps(core.particle_pipeline.particle_steps(source, backend, grid=grid))

    wall, _cpu, result = harness.timed(work, spec["repeats"])
    np.save(Path(spec["out"]) / f"memory_{spec['count']}.npy", result.volumes[0].data)
    return {"seconds": wall, "mass_error": result.report.as_dict()["mass_error"]}


class _Dense:
    def __init__(self, grid, fields, vectors):
        self.values = np.zeros(grid.shape, np.float32)

    def __call__(self, first, grids):
        values = grids["density"]
        self.values[tuple(slice(a, a + n) for a, n in zip(first, values.shape, strict=True))] = values


def _out_of_core(addon, spec):
    core = addon.core
    ooc = core.sph_out_of_core
    grid = _grid(core, spec["input"], spec["grid"])
    budget = ooc.parse_budget(spec["budget"])
    client = cluster = None
    run_tiles = None
    if spec.get("workers"):
        client, cluster = addon.addon.bridge.dask_bake.open_client(workers=spec["workers"])
        run_tiles = addon.addon.bridge.particles_out_of_core.dask_tiles(client, spec["backend"])
    backend = addon.addon.bridge.resample_passes.sph_pass(spec["backend"])
    # The sink of a benchmark keeps the dense grid (to compare), counted apart from the peak.
    keep = _Dense(grid, (), {})

    def work():
        with core.particle_readers.hdf5_chunks.HDF5Rows(spec["input"]) as rows:
            steps = ooc.out_of_core_steps(rows, backend, lambda *a: keep, budget=budget, grid=grid, run_tiles=run_tiles)
            return core.progress.run_steps(steps)

    try:
        wall, _cpu, result = harness.timed(work, spec["repeats"])
    finally:
        if client is not None:
            client.close()
            cluster.close()
    out = {"seconds": wall, "tile": result.tiling.tile, "planned_mb": result.planned_bytes / MIB,
           "timings": result.timings, "kept_mb": keep.values.nbytes / MIB}  # fmt: skip
    reference = Path(spec["out"]) / f"memory_{spec['count']}.npy"
    if reference.is_file():
        ref = np.load(reference)
        out["max_difference"] = float(np.abs(keep.values - ref).max() / np.abs(ref).max())
    return out


POINTS = {"memory": _in_memory, "out_of_core": _out_of_core}


def run_point(spec: dict) -> dict:
    addon = harness.open_addon()
    addon.gpu_shaders.gpu_context.init_gpu()
    base = _reset_peak()
    result = dict(spec)
    try:
        result.update(POINTS[spec["kind"]](addon, spec))
    except Exception as err:  # a refusal (MemoryLimit) or a failure: reported, with its peak
        result["error"] = f"{type(err).__name__}: {err}"
    result["peak_mb"] = (_peak_bytes() - base) / MIB
    if "kept_mb" in result:
        result["peak_mb"] -= result["kept_mb"]
    return result


def _child(spec: dict) -> dict:
    done = subprocess.run([sys.executable, __file__, "--point", json.dumps(spec)], capture_output=True, text=True)
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if done.returncode != 0 or not lines:
        return {**spec, "error": f"exit {done.returncode}: {done.stderr[-400:]}"}
    return json.loads(lines[-1])


def _sarracen(spec: dict) -> dict:
    prefix = str(Path(spec["out"]) / f"sarracen_{spec['count']}")
    side = 1.1
    args = [spec["npz"], prefix, str(spec["grid"]), "-0.05", "-0.05", "-0.05", str(side)]
    args += ["--repeats", str(max(1, spec["repeats"]))]
    t = time.perf_counter()
    try:
        _text, peak = run_peer([sys.executable, str(HERE / "sarracen_peer.py"), *args])
    except RuntimeError as err:
        return {**spec, "error": str(err)[-300:], "seconds": time.perf_counter() - t}
    return {**spec, "seconds": json.loads(Path(prefix + ".json").read_text())["wall"], "peak_mb": peak}


def _fmt(value, digits=2):
    return "-" if value is None else f"{value:,.{digits}f}"


def table(rows) -> str:
    columns = ["tool", "particles", "grid", "s", "peak MB", "budget", "tile", "max difference", "note"]
    body = []
    for r in rows:
        body.append([
            r["label"], f"{r['count']:,}", f"{r['grid']}^3", _fmt(r.get("seconds")), _fmt(r.get("peak_mb"), 0),
            r.get("budget", "-"), r.get("tile", "-"),
            "-" if "max_difference" not in r else f"{r['max_difference']:.2g}", r.get("error", "")[:160],
        ])  # fmt: skip
    return harness.markdown_table(columns, body)


def plot(rows, out: Path, budget: str) -> Path:
    """Time and peak memory against particles: in memory, out of core, Sarracen, the budget."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(9.0, 3.6))
    for label, style in (("VolViz GPU, in memory", "o-"), ("VolViz GPU, out of core", "s-"), ("Sarracen", "^--")):
        points = sorted((r["count"], r) for r in rows if r["label"].startswith(label) and "error" not in r)
        if not points:
            continue
        counts = [c for c, _ in points]
        left.loglog(counts, [r["seconds"] for _, r in points], style, label=label)
        right.loglog(counts, [r["peak_mb"] for _, r in points], style, label=label)
    right.axhline(parse_size_mb(budget), color="grey", linestyle=":", label=f"budget ({budget})")
    left.set(xlabel="particles", ylabel="seconds", title="time (256^3 grid)")
    right.set(xlabel="particles", ylabel="peak MB above start-up", title="peak memory")
    for axis in (left, right):
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=7)
    fig.tight_layout()
    path = out / "scaling_sph_out_of_core.png"
    fig.savefig(path, dpi=90)
    return path


def parse_size_mb(text: str) -> float:
    harness.source_tree()
    from volviz.core.sph_out_of_core import parse_budget

    return parse_budget(text) / MIB


def main(argv=None) -> int:
    if argv is None and len(sys.argv) > 2 and sys.argv[1] == "--point":
        print(json.dumps(run_point(json.loads(sys.argv[2]))))
        return 0
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", type=count_arg, nargs="+", default=[1_000_000, 10_000_000, 100_000_000])
    parser.add_argument("--grid", type=int, default=256)
    parser.add_argument("--budget", default="2G")
    parser.add_argument("--sarracen-max", type=count_arg, default=30_000_000)
    parser.add_argument("--dask-count", type=count_arg, default=1_000_000)
    parser.add_argument("--dask-budget", default="256M", help="the Dask rows' budget (small enough for 8+ tiles)")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument(
        "--kinds", nargs="+", default=["memory", "out_of_core", "sarracen", "dask"], help="which rows to run"
    )
    parser.add_argument("--plot", action="store_true", help="also plot time and peak against particles (--out)")
    parser.add_argument("--out", type=Path, default=Path("out/bench-ooc"))
    args = harness.parse_args(parser, SMOKE, argv)
    args.out.mkdir(parents=True, exist_ok=True)
    with_sarracen = harness.peer_installed("sarracen")
    rows = []
    counts = sorted(set(args.counts) | ({args.dask_count} if args.dask_count else set()))
    for count in counts:
        t = time.perf_counter()
        path = snapshot(args.out, count, with_sarracen and count <= args.sarracen_max)
        print(f"input {path.name}: {time.perf_counter() - t:.1f} s", file=sys.stderr)
        repeats = args.repeats if count < 30_000_000 else 0
        common = {"input": str(path), "count": count, "grid": args.grid, "repeats": repeats, "out": str(args.out)}
        if count in args.counts and "memory" in args.kinds:
            rows.append({**_child({**common, "kind": "memory", "backend": "gpu"}), "label": "VolViz GPU, in memory"})
        if count in args.counts and "out_of_core" in args.kinds:
            ooc = {**common, "kind": "out_of_core", "backend": "gpu", "budget": args.budget}
            rows.append({**_child(ooc), "label": f"VolViz GPU, out of core ({args.budget} budget)"})
        if count in args.counts and "sarracen" in args.kinds and with_sarracen and count <= args.sarracen_max:
            npz = str(path.with_suffix(".npz"))
            rows.append({**_sarracen({**common, "npz": npz}), "label": "Sarracen sph_interpolate (2 threads)"})
        if count == args.dask_count and "dask" in args.kinds:
            cpu = {**common, "kind": "out_of_core", "backend": "cpu", "budget": args.dask_budget, "repeats": 0}
            rows.append({**_child(cpu), "label": "VolViz CPU, out of core, one process"})
            rows.append({**_child({**cpu, "workers": 2}), "label": "VolViz CPU, out of core, Dask (2 workers)"})
        print(table(rows[-5:]), file=sys.stderr)
    print(table(rows))
    (args.out / "out_of_core.json").write_text(json.dumps(rows, indent=1))
    if args.plot:
        print(f"plot: {plot(rows, args.out, args.budget)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
