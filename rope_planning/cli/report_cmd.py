"""`rope-planning report`: comparison table, paired tests, success curve, plan-fidelity figures, time to
success and per-scene table of benchmark runs, and the success-versus-budget trend of several runs."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rope_planning.benchmark.budget_trend import budget_trend, plot_trend, trend_table
from rope_planning.benchmark.plan_fidelity import fidelity_table
from rope_planning.benchmark.report import (
    DEFAULT_BASELINE,
    SUCCESS_THRESHOLD,
    build_report,
    config_lines,
    load_trials,
    markdown_table,
    plot_success_curves,
)
from rope_planning.benchmark.scene_table import unsolved_scenes, write_scene_csv
from rope_planning.benchmark.time_to_success import plot_time_to_success
from rope_planning.cli.arg_types import output_file, positive_float
from rope_planning.errors import RopePlanningError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report",
        help="summarise benchmark runs: success with 95 %% CI, paired tests, curves, budget trend",
        description="Per method: success rate (final distance <= threshold) with a 95 % Wilson "
        "interval, median final distance, mean time, planning attempts and "
        "recoveries; per method against the baseline on the same scenes: exact "
        "McNemar test on success and Wilcoxon signed-rank test on final distance; per method the "
        "plan-fidelity figures (executed plans predicted to reach the goal that missed, true minus "
        "predicted final distance, actions in contact with obstacles, overstretch, drops, median "
        "time to success; docs/benchmark.md). "
        "Several runs (the same suite at different --budget) also give a success-versus-budget table.",
    )
    p.add_argument("runs", nargs="+", type=Path, help="benchmark --out folder(s) (or trials .jsonl files)")
    p.add_argument("--json", type=output_file, help="also write the full report as JSON here")
    p.add_argument("--plot", type=output_file, help="success-versus-threshold plot (.png, .svg or .pdf); one run only")
    p.add_argument("--trend-plot", type=output_file,
                   help="success-versus-budget plot of several runs (.png, .svg, .pdf)")
    p.add_argument("--html", type=output_file,
                   help="one self-contained page: tables, plot and a replay of every trial (re-simulated from the "
                        "recorded actions); one run only")
    p.add_argument("--csv", type=output_file, help="one row per trial (distances m, times s); one run only")
    p.add_argument("--scene-csv", type=output_file,
                   help="one row per scene: success, final distance and time of every method; one run only")
    p.add_argument("--time-plot", type=output_file,
                   help="time-to-success CDF per method (.png, .svg or .pdf); one run only")
    p.add_argument("--ompl-log", type=output_file,
                   help="OMPL benchmark log (for ompl_benchmark_statistics.py and Planner Arena); one run only")
    p.add_argument(
        "--baseline", default=DEFAULT_BASELINE, help=f"method to test against (default {DEFAULT_BASELINE})"
    )
    p.add_argument(
        "--threshold", type=positive_float, default=SUCCESS_THRESHOLD, metavar="METRES",
        help=f"success distance in m (default {SUCCESS_THRESHOLD:g}, the tasks' goal tolerance)"
    )
    p.set_defaults(func=run)


def _run_report(path: Path, args: argparse.Namespace) -> dict:
    """Print one run's header, table and notes; return its report dict."""
    trials, manifest, duplicates = load_trials(path)
    report = build_report(
        trials, method_order=manifest.get("methods", ()), threshold=args.threshold, baseline=args.baseline
    )
    expected = manifest.get("n_scenes")
    incomplete = {s["method"]: s["n"] for s in report["methods"] if expected and s["n"] < expected}
    report["run"] = {"path": str(path)} | {
        k: manifest.get(k)
        for k in ("task", "suite_name", "suite_id", "budget_s", "budget_clock", "seed", "trial_function", "n_scenes")
    } | {"planner_config": (manifest.get("trial_config") or {}).get("planner_config")}
    report["incomplete"] = incomplete
    report["duplicates_dropped"] = duplicates
    if manifest:
        print(
            f"{manifest['task']} on suite {manifest.get('suite_name')} ({manifest.get('suite_id')}), "
            f"budget {manifest['budget_s']:g} s, seed {manifest['seed']}, "
            f"trial function {manifest['trial_function']}"
        )
        for line in config_lines(manifest):
            print(line)
    print(markdown_table(report))
    print("\nplan fidelity (executed plans, actions; docs/benchmark.md):")
    print(fidelity_table(report))
    unsolved = unsolved_scenes(report["scenes"])
    if unsolved:
        print(f"scenes no method solved ({len(unsolved)} of {len(report['scenes']['rows'])}): {', '.join(unsolved)}")
    if not report["baseline"]:
        print(f"(no paired tests: baseline {args.baseline!r} is not in this run)")
    for method, n in incomplete.items():
        print(f"note: {method} has {n} of {expected} scenes finished (run incomplete)")
    if duplicates:
        print(f"note: {duplicates} duplicate trial(s) ignored (first kept)")
    old = sum(t.fidelity is not None and t.fidelity.contacts is None for t in trials)
    if old:
        print(f"note: {old} of {len(trials)} trial records predate record format 2: no contact or overstretch "
              "figures for them (—), plans judged at the report threshold")
    return report


def run(args: argparse.Namespace) -> int:
    if args.plot and len(args.runs) > 1:
        raise RopePlanningError("--plot draws one run's threshold curve; give one run (or use --trend-plot)")
    if len(args.runs) > 1 and (args.html or args.csv or args.ompl_log or args.scene_csv or args.time_plot):
        raise RopePlanningError("--html, --csv, --scene-csv, --time-plot and --ompl-log export one run; give one run")
    if args.trend_plot and len(args.runs) < 2:
        raise RopePlanningError("--trend-plot needs runs at two or more budgets")
    reports = []
    for i, path in enumerate(args.runs):
        if i:
            print()
        reports.append(_run_report(path, args))
    result: dict = reports[0]
    if len(reports) > 1:
        trend = budget_trend(reports)
        print(f"\nsuccess (scenes) by budget, {trend['task']}:")
        print(trend_table(trend))
        result = {"runs": reports, "trend": trend}
        if args.trend_plot:
            plot_trend(trend, args.trend_plot)
            print(f"wrote {args.trend_plot}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {args.json}")
    if args.plot:
        title = f"{reports[0]['run'].get('task') or ''} success versus goal threshold".strip()
        plot_success_curves(reports[0], args.plot, title=title)
        print(f"wrote {args.plot}")
    if args.time_plot:
        run = reports[0]["run"]
        plot_time_to_success(reports[0], args.time_plot, title=f"{run.get('task') or ''} time to success".strip(),
                             clock=run.get("budget_clock"), budget_s=run.get("budget_s"))
        print(f"wrote {args.time_plot}")
    if args.scene_csv:
        write_scene_csv(reports[0]["scenes"], args.scene_csv)
        print(f"wrote {args.scene_csv} ({len(reports[0]['scenes']['rows'])} scenes)")
    if args.html or args.csv or args.ompl_log:
        from rope_planning.cli.report_exports import write_exports

        write_exports(args.runs[0], reports[0], args.html, args.csv, args.ompl_log)
    return 0
