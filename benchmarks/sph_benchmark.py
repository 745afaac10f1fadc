"""SPH particles to a grid: the VolViz GPU pass and CPU reference beside Sarracen,
on the same 1,000,000 clumpy particles, bounds and kernel (cubic), in one run.

    .venv/bin/python benchmarks/sph_benchmark.py [--particles 1000000] [--resolutions 128 256]
        [--repeats 3] [--cpu-max 128] [--exact-voxels 128] [--out out/bench-sph] [--smoke]

Input (fixed seed): 8 Gaussian clumps plus 20 % uniform background in the unit
cube, m = 1/N, h = half the distance to the 32nd neighbour (as in
../shared/peers.md). The bounds are the cube holding every particle's whole
support, so all mass belongs on the grid. Columns: wall seconds (minimum of the
repeats after one untimed run: shader compile, numba compile), process CPU
seconds, total mass on the grid / particle mass - 1, and the L1 error of the
mass distribution (sum |rho - rho_ref| dV / M) against the reference: VolViz on
one level (no coarse grids: no prolongation blur), particles below a voxel as
their cell integrals (within 0.3-4 % of the exact ones per particle, tested
in tests/core/test_sph_resample.py), the others sampled at voxel centres. The last
column is independent of VolViz (``sph_reference.py``): the L1 error over a sample of
--exact-voxels voxels (three quarters drawn where the mass is, a quarter uniformly)
against the exact cell average of the SPH density, by brute-force quadrature.
Sarracen runs in its own process (numba's LLVM apart from Blender's), 2 threads (its
rows left out where it is not installed).
The GPU rows add with float image atomics where the driver has them (llvmpipe
does), one row with the portable compare-and-swap loop.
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
import sph_reference
from harness import timed

HERE = harness.HERE
SMOKE = {"particles": 2000, "resolutions": [16], "repeats": 1, "exact_voxels": 16}


def clumpy_particles(count: int, seed: int = 42):
    """(pos (N, 3), h (N,), m (N,)): 8 clumps + 20 % background, h from 32 neighbours."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    background = int(0.2 * count)
    clumped = count - background
    centres = rng.uniform(0.2, 0.8, (8, 3))
    widths = rng.uniform(0.03, 0.08, 8)
    which = rng.integers(0, 8, clumped)
    pos = np.concatenate(
        [centres[which] + rng.normal(size=(clumped, 3)) * widths[which, None], rng.uniform(0, 1, (background, 3))]
    )
    pos = np.clip(pos, 0.0, 1.0)
    distances, _ = cKDTree(pos).query(pos, k=33, workers=-1)
    h = 0.5 * distances[:, -1]
    return pos, h, np.full(len(pos), 1.0 / len(pos))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=1_000_000)
    parser.add_argument("--resolutions", type=int, nargs="+", default=[128, 256])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cpu-max", type=int, default=128, help="largest resolution for the (slow) CPU reference")
    parser.add_argument("--exact-voxels", type=int, default=128, help="voxels of the independent exact reference")
    parser.add_argument("--out", type=Path, default=Path("out/bench-sph"))
    args = harness.parse_args(parser, SMOKE, argv)
    args.out.mkdir(parents=True, exist_ok=True)
    with_sarracen = harness.peer_installed("sarracen")
    addon = harness.open_addon()
    core = addon.core
    addon.gpu_shaders.gpu_context.init_gpu()
    gpu_pass = addon.gpu_shaders.sph_deposit

    input_path = args.out / f"clumpy_{args.particles}.npz"
    if not input_path.is_file():
        pos, h, m = clumpy_particles(args.particles)
        np.savez(input_path, pos=pos, h=h, m=m)
    data = np.load(input_path)
    particles = core.particles.Particles(data["pos"], data["m"], data["h"])
    lo, hi = core.sph_grid.support_bounds(particles)
    side = float((hi - lo).max())
    total = float(particles.masses.sum())
    Settings = core.sph_deposit.DepositSettings

    rows = []
    for n in args.resolutions:
        grid = core.sph_grid.make_grid(lo, lo + side, resolution=n)
        dv = grid.voxel_volume

        def volviz(settings, backend, grid=grid, float_atomics=None):
            def resample():
                plan = core.sph_deposit.plan_deposit(particles, grid, ["density"], settings)
                if backend == "gpu":
                    return gpu_pass.resample_gpu(plan, float_atomics)[0]["density"]
                return core.sph_deposit.resample_cpu(plan)[0]["density"]

            return resample

        reference = volviz(Settings(level_h=float("inf")), "gpu")().astype(np.float64)
        voxels = sph_reference.sample_voxels(reference, args.exact_voxels)
        pos, h, m = data["pos"], data["h"], data["m"]
        exact = sph_reference.voxel_means(pos, h, m, grid.origin, grid.spacing, voxels)
        finer = sph_reference.voxel_means(pos, h, m, grid.origin, grid.spacing, voxels[:16], 2 * sph_reference.SUB)
        quadrature = float(np.abs(exact[:16] - finer).sum() / finer.sum())
        print(f"{n}^3: exact reference on {len(voxels)} voxels, quadrature error {quadrature:.1e} (L1, SUB vs 2 SUB)")
        exact_of = (voxels, exact, quadrature)
        # One (label, method, repeats) a row, as the table prints them (fmt: skip).
        runs = [
            ("VolViz GPU, default (cell integrals below a voxel, levels above h = 1.5 voxels)",
             volviz(Settings(), "gpu"), args.repeats),
            ("VolViz GPU, compare-and-swap adds (drivers without float atomics), default settings",
             volviz(Settings(), "gpu", float_atomics=False), args.repeats),
            ("VolViz GPU, one level (the reference)", volviz(Settings(level_h=float("inf")), "gpu"), 1),
            ("VolViz GPU, accurate (levels above h = 2 voxels)", volviz(Settings(level_h=2.0), "gpu"), args.repeats),
            ("VolViz GPU, 2 sub-points below a voxel (before), levels above h = 2",
             volviz(Settings(box_h=0.0, level_h=2.0), "gpu"), args.repeats),
            ("VolViz GPU, fast (levels above h = 1 voxel)", volviz(Settings(level_h=1.0), "gpu"), args.repeats),
            ("VolViz GPU, fastest (levels above h = 0.5, point samples)",
             volviz(Settings(level_h=0.5, box_h=0.0, subsamples=1), "gpu"), args.repeats),
        ]  # fmt: skip
        if n <= args.cpu_max:
            runs.append(("VolViz CPU reference, default", volviz(Settings(), "cpu"), 0))
        for label, run, repeats in runs:
            wall, cpu, density = timed(run, repeats)
            rows.append(_row(label, n, wall, cpu, density, reference, dv, total, exact_of))
            print(_format(rows[-1]), flush=True)
        if not with_sarracen:
            continue
        prefix = str(args.out / f"sarracen_{n}")
        subprocess.run(
            [
                sys.executable,
                str(HERE / "sarracen_peer.py"),
                str(input_path),
                prefix,
                str(n),
                *map(str, lo),
                str(side),
                "--repeats",
                str(args.repeats),
            ],
            check=True,
        )
        info = json.loads(Path(prefix + ".json").read_text())
        rows.append(
            _row(
                f"Sarracen {info['version']}, normalize=False, 2 threads",
                n,
                info["wall"],
                info["cpu"],
                np.load(prefix + ".npy"),
                reference,
                dv,
                total,
                exact_of,
            )
        )
        print(_format(rows[-1]), flush=True)
    table = _table(rows) + "\n\n" + _add_floor(gpu_pass)
    print(table)
    (args.out / "sph_benchmark.md").write_text(table + "\n")
    (args.out / "sph_benchmark.json").write_text(json.dumps(rows, indent=2))
    return 0


# What one voxel add costs this driver, apart from any kernel: ADD_GROUPS workgroups of 64
# invocations each adding 1.0 ADDS times into a 128^3 R32F image along a stride.
ADD_GROUPS, ADDS = 1024, 512
_ADD_SOURCE = """
void main()
{
  uint a = (gl_WorkGroupID.x * 977u + gl_LocalInvocationID.x * 131u) % 4096u;
  for (int it = 0; it < ADDS; it++) {
    imageAtomicAdd(grid, ivec3(int(a) % 128, int(a) / 128, int(gl_WorkGroupID.x) % 128), 1.0);
    a = (a + 61u + uint(it)) % 4096u;
  }
}
"""


def _add_floor(gpu_pass, repeats: int = 3) -> str:
    """A line: the driver's time for one float image atomic add (the deposit's voxel
    write), the floor under a deposit of so many adds whatever its kernel costs."""
    import gpu

    if not gpu_pass.float_atomics_supported():
        return "(this driver has no float image atomics: no add floor measured)"
    info = gpu.types.GPUShaderCreateInfo()
    info.image(0, "R32F", "FLOAT_3D", "grid", qualifiers={"READ", "WRITE"})
    info.local_group_size(64, 1, 1)
    info.define("ADDS", str(ADDS))
    info.compute_source(gpu_pass.extension_line() + _ADD_SOURCE)
    shader = gpu.shader.create_from_info(info)
    image = gpu.types.GPUTexture((128, 128, 128), format="R32F")
    best = float("inf")
    for _ in range(repeats + 1):
        image.clear(format="FLOAT", value=(0.0,))
        start = time.perf_counter()
        shader.bind()
        shader.image("grid", image)
        gpu.compute.dispatch(shader, ADD_GROUPS, 1, 1)
        total = float(np.asarray(image.read(), dtype=np.float32).sum(dtype=np.float64))
        best = min(best, time.perf_counter() - start)
    adds = ADD_GROUPS * 64 * ADDS
    if total != adds:
        return f"(the add floor's image sums to {total:.0f}, not {adds}: not measured)"
    return (
        f"This driver's float image atomic add, no kernel: {best / adds * 1e9:.1f} ns an add "
        f"({adds / 1e6:.0f}M adds into a 128^3 image in {best:.3f} s, best of {repeats})"
    )


def _row(label, n, wall, cpu, density, reference, dv, total, exact_of) -> dict:
    density = np.asarray(density, dtype=np.float64)
    voxels, exact, quadrature = exact_of
    return {
        "l1_exact": sph_reference.sampled_l1(density, voxels, exact),
        "exact_quadrature_error": quadrature,
        "method": label,
        "resolution": n,
        "wall_s": wall,
        "cpu_s": cpu,
        "mass_error": float(density.sum() * dv / total - 1),
        "l1_error": float(np.abs(density - reference).sum() * dv / total),
    }


def _cells(row) -> list:
    return [row["method"], f"{row['resolution']}^3", f"{row['wall_s']:.2f}", f"{row['cpu_s']:.2f}"] + [
        f"{row['mass_error']:+.1e}",
        f"{row['l1_error']:.4f}",
        f"{row['l1_exact']:.4f}",
    ]


def _format(row) -> str:
    return harness.table_row(_cells(row))


def _table(rows) -> str:
    columns = ["method", "grid", "wall s", "CPU s", "mass error", "L1 vs reference", "L1 vs exact (sampled)"]
    lines = [harness.markdown_table(columns, [_cells(r) for r in rows])]
    for n in sorted({r["resolution"] for r in rows}):
        at_n = [r for r in rows if r["resolution"] == n]
        peer = next((r for r in at_n if r["method"].startswith("Sarracen")), None)
        if peer is None:  # Sarracen is not installed
            continue
        ours = next(r for r in at_n if r["method"].startswith("VolViz GPU, default"))
        lines.append(f"\n{n}^3: Sarracen / VolViz GPU default = {peer['wall_s'] / ours['wall_s']:.2f}x")
        gpu = [r for r in at_n if r["method"].startswith("VolViz GPU") and r["l1_exact"] <= peer["l1_exact"]]
        if gpu:
            best = min(gpu, key=lambda r: r["wall_s"])
            speedup = peer["wall_s"] / best["wall_s"]
            lines.append(
                f"{n}^3: at no larger error against the exact reference than Sarracen's ({peer['l1_exact']:.4f}), the"
                f" fastest VolViz GPU setting ({best['method']}, {best['l1_exact']:.4f}) is {speedup:.2f}x its speed"
            )
        lines.append(
            f"{n}^3: error against the exact reference, Sarracen / VolViz default = "
            f"{peer['l1_exact'] / max(ours['l1_exact'], 1e-12):.0f}x (the exact reference's quadrature error "
            f"{ours['exact_quadrature_error']:.1e})"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
