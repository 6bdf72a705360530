"""Regenerate the fixed test-scene suites in data/suites/ (100 scenes per task + a 5-scene quick suite).

    python scripts/make_suites.py [--out data/suites] [--tasks dragging,dual]

The quick suite holds the first scenes of the full one (same seeds), so quick results are a subset.
Deterministic: rerunning rewrites byte-identical files.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rope_planning.benchmark.suites import FULL_SUITE_SIZE, QUICK_SUITE_SIZE, make_suite
from rope_planning.tasks import task_names


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("data/suites"))
    parser.add_argument("--tasks", default=",".join(task_names()))
    parser.add_argument("--scenes", type=int, default=FULL_SUITE_SIZE)
    parser.add_argument("--quick", type=int, default=QUICK_SUITE_SIZE)
    args = parser.parse_args()
    for task in args.tasks.split(","):
        t0 = time.perf_counter()
        full = make_suite(task, args.out / task, n_scenes=args.scenes, name=task)
        quick = make_suite(task, args.out / f"{task}_quick", n_scenes=args.quick, name=f"{task}_quick")
        print(f"{task}: {len(full)} scenes in {args.out / task} (id {full.suite_id}), {len(quick)} in "
              f"{args.out / (task + '_quick')} (id {quick.suite_id}); {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
