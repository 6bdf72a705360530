"""The benchmark's own cost: scheduling and recording per trial, measured with trials that do nothing.

    python scripts/bench/bench_benchmark.py [--suite data/suites/dragging] [--methods 4] [--ray]

1. `noop` trials (return at once) over the whole suite x N methods, with 1 worker (in-process),
   2 local worker processes, and (--ray) a new private local Ray instance: wall time per trial is the
   overhead (pool start-up included), to set against a trial's budget (180 s in the reference);
   a run of one scene shows the start-up alone. Medians of repeated runs (the machine is shared).
2. The durable append alone (json + write + flush + fsync per line).
3. `synthetic` trials that sleep 0.5 s, on 2 workers: parallel efficiency = ideal / measured wall.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from rope_planning.benchmark.runner import run_benchmark
from rope_planning.benchmark.suites import load_suite
from rope_planning.benchmark.trial_functions import noop_trial, synthetic_trial
from rope_planning.benchmark.trial_log import TrialLog
from rope_planning.parallel import BackendConfig

METHODS = ("classifier+recovery", "classifier", "classifier+random-recovery", "no-classifier", "full-dynamics",
           "ensemble-gating", "collision-checking", "mppi")


def _noop_run(suite, methods, workers: int, backend: str, root: Path, n_scenes: int) -> tuple[int, float]:
    out = Path(tempfile.mkdtemp(dir=root))
    t0 = time.perf_counter()
    address = "local" if backend == "ray" else None  # a new private Ray instance, never someone else's
    s = run_benchmark(suite, methods, out, noop_trial, "noop", budget_s=0.0,
                      backend=BackendConfig(workers, backend, address), max_scenes=n_scenes, progress=False)
    return s.finished, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", type=Path, default=Path("data/suites/dragging"))
    parser.add_argument("--methods", type=int, default=4, help="how many method names per scene")
    parser.add_argument("--ray", action="store_true", help="also measure the Ray backend (local cluster)")
    args = parser.parse_args()
    suite = load_suite(args.suite)
    methods = list(METHODS[: args.methods])
    root = Path(tempfile.mkdtemp(prefix="bench_benchmark_"))
    print(f"suite {suite.name}: {len(suite)} scenes x {len(methods)} methods, noop trials")
    setups = [(1, "local"), (2, "local")] + ([(2, "ray")] if args.ray else [])
    for workers, backend in setups:
        reps = 2 if backend == "ray" else 3
        small = [_noop_run(suite, methods, workers, backend, root, 1)[1] for _ in range(reps)]
        runs = [_noop_run(suite, methods, workers, backend, root, len(suite)) for _ in range(reps)]
        n, wall, start = runs[0][0], statistics.median(w for _, w in runs), statistics.median(small)
        further = 1e3 * (wall - start) / (n - len(methods))
        print(f"  {backend:5s} workers={workers}: {n} trials in {wall:.2f} s ({1e3 * wall / n:.2f} ms per trial, "
              f"start-up included); a {len(methods)}-trial run: {start:.2f} s; so {further:.2f} ms per further "
              f"trial [medians of {reps}]")

    log = TrialLog(root / "append.jsonl")
    entry = {"scene": "scene_000", "method": "classifier", "record": noop_trial("dragging", "x.json", "m", 0, 0)}
    n = 500
    t0 = time.perf_counter()
    for _ in range(n):
        log.append(entry)
    print(f"  durable append (write + fsync): {1e3 * (time.perf_counter() - t0) / n:.3f} ms per trial")

    out = Path(tempfile.mkdtemp(dir=root))
    sleep_s, n_scenes = 0.5, 10
    t0 = time.perf_counter()
    s = run_benchmark(suite, methods[:2], out, synthetic_trial, "synthetic", budget_s=sleep_s,
                      backend=BackendConfig(workers=2), max_scenes=n_scenes, progress=False)
    wall = time.perf_counter() - t0
    ideal = s.finished * sleep_s / 2
    print(f"synthetic {sleep_s} s trials, 2 workers: {s.finished} trials in {wall:.2f} s (ideal {ideal:.2f} s, "
          f"efficiency {100 * ideal / wall:.0f} % with the pool start-up)")


if __name__ == "__main__":
    main()
