"""The power of ``volviz check`` (emission style: Cycles against ``volviz_ea``): which bias of
the image mean it detects, at given samples per pixel, runs and image size, measured by
injecting known biases into real Cycles runs of a real file.

Input: nibabel's own ``anatomical.nii`` (an MRI), imported as a user does (``import-grid``,
its default preset, no world), viewed by the import's camera. N Cycles runs are rendered at
each spp, and the reference once. For every (spp, runs) the check (``compare_to_deterministic``)
is run on random sets of that many runs, each multiplied by 1 + b for an injected bias b (the
emission style's image is linear in the TF's colour: the same as a TF b brighter), and the
fraction of sets that fail is the detection rate. Beside it, the peer: the usual test of K
image means with K - 1 degrees of freedom (what the check did before pooling its blocks).

The runs carry Cycles' own residual against the reference (its "b = 0" row's relative
difference); the injected bias adds to it.

Usage: .venv/bin/python benchmarks/check_power.py [--size 96 72] [--spp 32 64] [--pool 16]
       [--sets 200] [--runs 3 4 8] [--smoke]
Prints a markdown table.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import harness
import numpy as np

BIASES = (0.0, 0.0025, 0.005, 0.01, 0.02)
RUNS = (3, 4, 8)
SMOKE = {"size": (16, 12), "spp": [1], "pool": 3, "sets": 5, "runs": [3]}


def _scene(addon, folder: Path, size):
    """The MRI imported with its default preset and camera, at ``size`` pixels, no world."""
    import nibabel

    from_file = Path(nibabel.__file__).parent / "tests" / "data" / "anatomical.nii"
    setup = addon.addon.bridge.scene_setup
    scene = setup.reset_to_empty_scene()
    result = addon.addon.bridge.import_grid.import_grid(
        from_file, folder / "anatomical.vdb", collection=scene.collection
    )
    scene.render.resolution_x, scene.render.resolution_y = size
    setup.render_ready(scene, setup.LOOK_NONE)
    scene.render.resolution_percentage = 100
    return scene, result


def _peer(runs, reference, alpha: float) -> bool:
    """The test of the K image means (K - 1 degrees of freedom) at the check's rate: passed?"""
    from scipy import stats

    means = runs.mean(axis=(1, 2, 3))
    se = means.std(ddof=1) / np.sqrt(len(means))
    t = (means.mean() - reference.mean()) / se
    return abs(t) <= stats.t.ppf(1.0 - alpha / 4.0, len(means) - 1)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, nargs=2, default=(96, 72), metavar=("W", "H"))
    parser.add_argument("--spp", type=int, nargs="+", default=(32, 64))
    parser.add_argument("--pool", type=int, default=16, help="Cycles runs rendered at each spp")
    parser.add_argument("--sets", type=int, default=200, help="random sets of runs per row")
    parser.add_argument("--runs", type=int, nargs="+", default=RUNS)
    args = harness.parse_args(parser, SMOKE, argv)

    with tempfile.TemporaryDirectory() as tmp:
        addon = harness.open_addon()
        noise = addon.reference.noise_statistics
        ea = addon.reference.emission_absorption
        effects = addon.core.effects.Effects.for_medium(albedo=0.0, emission=True, environment=False)
        cycles = addon.addon.bridge.cycles_render
        scene, _ = _scene(addon, Path(tmp), args.size)
        question = addon.addon.bridge.scene_snapshot.emission_question(scene)
        t = time.perf_counter()
        reference = ea.render_reference(question.volume, question.tf, question.camera, pixel_samples=8)[..., :3]
        print(f"volviz_ea: {time.perf_counter() - t:.1f} s", file=sys.stderr)
        rng = np.random.default_rng(0)
        print(f"# The check's power on nibabel's anatomical.nii at {args.size[0]}x{args.size[1]}\n")
        columns = ["spp", "runs", "stated detectable bias (median)", "relative difference, b = 0 (median)"]
        print(harness.table_header(columns + [f"detected at b = {100 * b:g} %: check / peer" for b in BIASES]))
        for spp in args.spp:
            pool, seconds = [], 0.0
            for seed in range(args.pool):
                t = time.perf_counter()
                cycles.configure_cycles(scene, effects, cycles.CyclesSettings(samples=spp, seed=seed))
                pool.append(cycles.render_cycles(scene)[..., :3])
                seconds += time.perf_counter() - t
            pool = np.array(pool, dtype=np.float64)
            print(f"{spp} spp: {seconds / args.pool:.2f} s a Cycles run", file=sys.stderr)
            for k in args.runs:
                sets = [rng.choice(args.pool, size=k, replace=False) for _ in range(args.sets)]
                stated = [noise.compare_to_deterministic(pool[s], reference, samples_per_pixel=spp) for s in sets]
                cells = []
                for b in BIASES:
                    check = np.mean(
                        [
                            not noise.compare_to_deterministic(
                                pool[s] * (1 + b), reference, samples_per_pixel=spp
                            ).passed
                            for s in sets
                        ]
                    )
                    peer = np.mean([not _peer(pool[s] * (1 + b), reference, noise.FALSE_ALARM_RATE) for s in sets])
                    cells.append(f"{check:.2f} / {peer:.2f}")
                stated_bias = f"{100 * np.median([r.detectable_bias for r in stated]):.2f} %"
                difference = f"{100 * np.median([r.relative_difference for r in stated]):+.3f} %"
                print(harness.table_row([spp, k, stated_bias, difference, *cells]))
                sys.stdout.flush()


if __name__ == "__main__":
    main()
