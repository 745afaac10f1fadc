"""The long fuzz run: every seed format, every deterministic mutation (truncations
at every header byte and structure boundary, header fields set to NaN, Inf, 0, negative,
fractional and huge) and as many random byte flips as asked, each case read by VolViz's
readers in a child process with a memory limit and a timeout; prints the counts per format
and outcome, then every failure (the file, what was done, what came back).

    .venv/bin/python scripts/fuzz.py --all --flips 100 --seed 5 --workers 2
    .venv/bin/python scripts/fuzz.py --per-seed 60 --seed 1 [--only nii,npz] [--keep DIR]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import fuzz_inputs  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-seed", type=int, default=60, help="mutated cases per seed file (default 60)")
    parser.add_argument("--all", action="store_true", help="every deterministic mutation of every seed")
    parser.add_argument("--flips", type=int, default=0, help="random byte-flip cases per seed besides")
    parser.add_argument("--seed", type=int, default=1, help="random seed of the mutations")
    parser.add_argument("--only", default=None, help="comma-separated seed names (default: all)")
    parser.add_argument("--timeout", type=float, default=fuzz_inputs.TIMEOUT_S, help="seconds per case")
    parser.add_argument("--workers", type=int, default=1, help="child processes reading at once")
    parser.add_argument("--keep", type=Path, default=None, help="write the cases here and keep them")
    args = parser.parse_args()
    only = set(args.only.split(",")) if args.only else None
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        per_seed = None if args.all else args.per_seed
        cases = fuzz_inputs.cases(folder, per_seed, args.seed, only, flips=args.flips)
        print(f"{len(cases)} cases written ({fuzz_inputs.elapsed(start)})", file=sys.stderr, flush=True)

        def progress(done, total):
            if done % 250 == 0 or done == total:
                print(f"{done}/{total} cases ({fuzz_inputs.elapsed(start)})", file=sys.stderr, flush=True)

        results = fuzz_inputs.run_cases(cases, args.timeout, progress, workers=args.workers, home=folder / "home")
        print(file=sys.stderr)
    print(fuzz_inputs.summary(results))
    print(f"\n{len(results)} cases in {fuzz_inputs.elapsed(start)}")
    bad = fuzz_inputs.failures(results)
    for case, result in bad:
        print(f"- {case.fmt} [{case.mutation}] {case.path}: {result['outcome']}: {result['detail']}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
