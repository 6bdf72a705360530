"""How fast each `rope-planning` command starts: wall-clock seconds of whole subprocesses.

    python scripts/bench/bench_startup.py [--runs 5] [--tree DIR] [--json OUT]

Each case runs `python -m rope_planning.cli.main ...` in a fresh process `--runs` times and reports
the median (and min, max). `--help` cases measure the start alone (every command's parser is built,
and whatever its module imports); `scene`/`view` run for real on a free scene; `inspect`/`report`
on a missing folder return after their imports with a one-line error. References: a bare
interpreter and `import torch`. `--tree DIR` times the package found in DIR (put first on
PYTHONPATH), e.g. an old commit from `git archive`, for before/after figures in docs/performance.md.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rope_planning.atomic_files import atomic_write_text


def cases(tmp: Path) -> list[tuple[str, list[str]]]:
    scene, page, missing = str(tmp / "s.json"), str(tmp / "s.html"), str(tmp / "missing")
    cli = ["-m", "rope_planning.cli.main"]
    return [
        ("python (bare interpreter)", ["-c", "pass"]),
        ("python -c 'import torch'", ["-c", "import torch"]),
        ("rope-planning --help", [*cli, "--help"]),
        ("rope-planning scene --help", [*cli, "scene", "--help"]),
        ("rope-planning inspect --help", [*cli, "inspect", "--help"]),
        ("rope-planning view --help", [*cli, "view", "--help"]),
        ("rope-planning report --help", [*cli, "report", "--help"]),
        ("rope-planning plan --help", [*cli, "plan", "--help"]),
        ("scene --task dragging --kind free (whole run)", [*cli, "scene", "--task", "dragging", "--kind", "free",
                                                          "--out", scene]),
        ("view --scene s.json --html (whole run)", [*cli, "view", "--scene", scene, "--html", page]),
        ("inspect MISSING (imports, one-line error)", [*cli, "inspect", missing]),
        ("report MISSING (imports, one-line error)", [*cli, "report", missing]),
    ]


def time_case(argv: list[str], runs: int, env: dict[str, str], cwd: Path) -> list[float]:
    times = []
    for _ in range(runs):
        started = time.perf_counter()
        subprocess.run([sys.executable, *argv], env=env, cwd=cwd, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL, timeout=300)
        times.append(time.perf_counter() - started)
    return times


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="runs per case; the median is reported (default 5)")
    parser.add_argument("--tree", type=Path, help="time the rope_planning package in this folder instead")
    parser.add_argument("--json", type=Path, help="also write the figures (seconds) to this JSON file")
    args = parser.parse_args(argv)
    env = dict(os.environ)
    if args.tree:
        env["PYTHONPATH"] = os.pathsep.join([str(args.tree.resolve()), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        print(f"| case | median s | min s | max s |  ({args.runs} runs, {os.cpu_count()} CPUs, "
              f"load {os.getloadavg()[0]:.1f})\n|---|---|---|---|", flush=True)
        for name, case in cases(tmp_path):
            t = time_case(case, args.runs, env, tmp_path)
            rows[name] = {"median": statistics.median(t), "min": min(t), "max": max(t)}
            print(f"| {name} | {statistics.median(t):.2f} | {min(t):.2f} | {max(t):.2f} |", flush=True)
    if args.json:
        atomic_write_text(args.json, json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
