"""The long fuzz run (#22): every seed format, as many mutations as asked, each case read
by VolViz's readers in a child process with a memory limit and a timeout; prints the
counts per format and outcome, then every failure (the file, what was done, what came back).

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
    parser.add_argument("--seed", type=int, default=1, help="random seed of the mutations")
    parser.add_argument("--only", default=None, help="comma-separated seed names (default: all)")
    parser.add_argument("--timeout", type=float, default=fuzz_inputs.TIMEOUT_S, help="seconds per case")
    parser.add_argument("--keep", type=Path, default=None, help="write the cases here and keep them")
    args = parser.parse_args()
    only = set(args.only.split(",")) if args.only else None
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        cases = fuzz_inputs.cases(folder, args.per_seed, args.seed, only)

        def progress(done, total):
            if done % 25 == 0 or done == total:
                print(f"{done}/{total} cases ({fuzz_inputs.elapsed(start)})", file=sys.stderr, flush=True)

        results = fuzz_inputs.run_cases(cases, args.timeout, progress)
        print(file=sys.stderr)
    print(fuzz_inputs.summary(results))
    print(f"\n{len(results)} cases in {fuzz_inputs.elapsed(start)}")
    bad = fuzz_inputs.failures(results)
    for case, result in bad:
        print(f"- {case.fmt} [{case.mutation}] {case.path}: {result['outcome']}: {result['detail']}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
