"""How fast does each command stop on SIGTERM? (target: within 5 s, workers included)

    python scripts/bench/bench_stop_latency.py [--repeats 3]

Starts each command in a subprocess, waits until it is doing real work (a first chunk, trial, epoch
or planning line), sends SIGTERM to the command's own process (not its group: it must stop its
workers itself) and measures the seconds until it has exited, and until its last child has gone.
The tests (tests/test_reliability_cli.py) check that each command stops and keeps what it wrote;
this script measures how fast, so that machine load cannot turn a latency target into a flaky test.
"""

from __future__ import annotations

import argparse
import json
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import psutil

from rope_planning.atomic_files import atomic_write_text
from rope_planning.benchmark.suites import make_suite
from rope_planning.data import CollectConfig, collect_dataset
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task

REPO = Path(__file__).resolve().parents[2]


def _start(argv: list[str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "rope_planning.cli.main", *argv], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)


def _stop(proc: subprocess.Popen, ready: Callable[[], bool], wait_s: float = 180.0) -> tuple[float, float]:
    """(seconds to exit, seconds until no child is left) after SIGTERM, once `ready()`."""
    deadline = time.monotonic() + wait_s
    while not ready():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise RuntimeError(f"{proc.args[3:]} ended or stalled before the point to interrupt")
        time.sleep(0.05)
    children = psutil.Process(proc.pid).children(recursive=True)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    exited = time.monotonic() - t0
    psutil.wait_procs(children, timeout=30)
    return exited, time.monotonic() - t0


def cases(tmp: Path) -> dict[str, Callable[[int], tuple[float, float]]]:
    scene = tmp / "scene.json"
    generate_scene(make_task("dragging"), "cluttered", 0).save(scene)
    suite = tmp / "suite"
    make_suite("dragging", suite, n_scenes=6)
    data = tmp / "data"
    collect_dataset(make_task("dragging"), CollectConfig(scenes="free", trajectories=8, steps=10, seed=1),
                    data, progress=False)

    def collect(i: int) -> tuple[float, float]:
        out = tmp / f"collect{i}"
        proc = _start(["collect", "--task", "dragging", "--scenes", "free", "--trajectories", "200", "--steps", "20",
                       "--chunk-size", "1", "--workers", "2", "--out", str(out)])
        return _stop(proc, lambda: len(list(out.glob("chunk_*.npz"))) >= 2)

    def benchmark(i: int) -> tuple[float, float]:
        out = tmp / f"bench{i}"
        proc = _start(["benchmark", "--task", "dragging", "--suite", str(suite),
                       "--methods", "classifier,no-classifier", "--trial", "synthetic", "--budget", "5",
                       "--workers", "2", "--out", str(out), "--quiet"])
        return _stop(proc, lambda: (out / "trials.jsonl").exists() and (out / "trials.jsonl").stat().st_size > 0)

    def train(i: int) -> tuple[float, float]:
        run = tmp / f"train{i}"
        proc = _start(["train", "dynamics", "--data", str(data), "--out", str(run), "--quiet",
                       "train.max_epochs=100000", "train.patience=100000"])
        metrics = run / "metrics.jsonl"
        return _stop(proc, lambda: metrics.exists() and metrics.stat().st_size > 0)

    far = tmp / "far.json"  # a goal in a far corner: several attempts, not one quick plan
    atomic_write_text(far, json.dumps({**json.loads(scene.read_text()), "goal": [0.75, -0.75, 0.015]}))

    def plan(i: int) -> tuple[float, float]:
        proc = _start(["plan", "--scene", str(far), "--method", "no-classifier", "--budget", "300",
                       "--budget-clock", "wall"])
        lines: list[str] = []
        return _stop(proc, lambda: lines.append(proc.stdout.readline()) or lines[-1].startswith("  "))

    return {"collect --workers 2": collect, "benchmark --workers 2": benchmark, "train dynamics": train,
            "plan": plan}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        print("| command | exit after SIGTERM, median (max) s | last child gone, median (max) s |")
        print("|---|---|---|")
        for name, run in cases(Path(tmp)).items():
            runs = [run(i) for i in range(args.repeats)]
            ex, gone = [r[0] for r in runs], [r[1] for r in runs]
            print(f"| {name} | {statistics.median(ex):.2f} ({max(ex):.2f}) | "
                  f"{statistics.median(gone):.2f} ({max(gone):.2f}) |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
