"""`rope-planning report`: the comparison table, paired tests and success curve of a benchmark run."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rope_planning.benchmark.report import (
    DEFAULT_BASELINE,
    SUCCESS_THRESHOLD,
    build_report,
    load_trials,
    markdown_table,
    plot_success_curves,
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report",
        help="summarise a benchmark run: success with 95 %% CI, paired tests, curve",
        description="Per method: success rate (final distance <= threshold) with a 95 % Wilson "
        "interval, median final distance, mean time, planning attempts and "
        "recoveries; per method against the baseline on the same scenes: exact "
        "McNemar test on success and Wilcoxon signed-rank test on final distance.",
    )
    p.add_argument("run", type=Path, help="benchmark --out folder (or a trials .jsonl file)")
    p.add_argument("--json", type=Path, help="also write the full report as JSON here")
    p.add_argument("--plot", type=Path, help="success-versus-threshold plot (.png, .svg or .pdf)")
    p.add_argument(
        "--baseline", default=DEFAULT_BASELINE, help=f"method to test against (default {DEFAULT_BASELINE})"
    )
    p.add_argument(
        "--threshold", type=float, default=SUCCESS_THRESHOLD, help="success distance in m (default 0.05)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    trials, manifest, duplicates = load_trials(args.run)
    report = build_report(
        trials, method_order=manifest.get("methods", ()), threshold=args.threshold, baseline=args.baseline
    )
    expected = manifest.get("n_scenes")
    incomplete = {s["method"]: s["n"] for s in report["methods"] if expected and s["n"] < expected}
    report["run"] = {
        k: manifest.get(k)
        for k in ("task", "suite_name", "suite_id", "budget_s", "seed", "trial_function", "n_scenes")
    }
    report["incomplete"] = incomplete
    report["duplicates_dropped"] = duplicates
    if manifest:
        print(
            f"{manifest['task']} on suite {manifest.get('suite_name')} ({manifest.get('suite_id')}), "
            f"budget {manifest['budget_s']:g} s, seed {manifest['seed']}, "
            f"trial function {manifest['trial_function']}"
        )
    print(markdown_table(report))
    if not report["baseline"]:
        print(f"(no paired tests: baseline {args.baseline!r} is not in this run)")
    for method, n in incomplete.items():
        print(f"note: {method} has {n} of {expected} scenes finished (run incomplete)")
    if duplicates:
        print(f"note: {duplicates} duplicate trial(s) ignored (first kept)")
    if args.json:
        args.json.write_text(json.dumps(report, indent=1) + "\n")
        print(f"wrote {args.json}")
    if args.plot:
        title = f"{manifest.get('task', '')} success versus goal threshold".strip()
        plot_success_curves(report, args.plot, title=title)
        print(f"wrote {args.plot}")
    return 0
