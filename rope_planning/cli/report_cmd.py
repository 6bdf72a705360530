"""`rope-planning report`: comparison table, paired tests, success curve, plan-fidelity figures, time to
success and per-scene table of benchmark runs, and the success-versus-budget trend of several runs."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rope_planning.atomic_files import atomic_write_text
from rope_planning.benchmark.budget_trend import budget_trend, plot_trend, trend_table
from rope_planning.benchmark.plan_fidelity import fidelity_table
from rope_planning.benchmark.report import (
    DEFAULT_BASELINE,
    SUCCESS_THRESHOLD,
    markdown_table,
    plot_success_curves,
    run_report,
)
from rope_planning.benchmark.report_model import BenchmarkReport
from rope_planning.benchmark.scene_table import unsolved_scenes, write_scene_csv
from rope_planning.benchmark.time_to_success import plot_time_to_success
from rope_planning.cli.arg_types import add_mkdir, input_path, output_file, output_file_of, positive_float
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
    p.add_argument("runs", nargs="+", type=input_path, help="benchmark --out folder(s) (or trials .jsonl files)")
    p.add_argument("--json", type=output_file_of(".json"), help="also write the full report as JSON here")
    p.add_argument("--plot", type=output_file_of(".png", ".svg", ".pdf"),
                   help="success-versus-threshold plot (.png, .svg or .pdf); one run only")
    p.add_argument("--trend-plot", type=output_file_of(".png", ".svg", ".pdf"),
                   help="success-versus-budget plot of several runs (.png, .svg, .pdf)")
    p.add_argument("--html", type=output_file_of(".html"),
                   help="one self-contained page: tables, plot and a replay of every trial (re-simulated from the "
                        "recorded actions); one run only")
    p.add_argument("--csv", type=output_file_of(".csv"), help="one row per trial (distances m, times s); one run only")
    p.add_argument("--scene-csv", type=output_file_of(".csv"),
                   help="one row per scene: success, final distance and time of every method; one run only")
    p.add_argument("--time-plot", type=output_file_of(".png", ".svg", ".pdf"),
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
    add_mkdir(p)
    p.set_defaults(func=run)


def _run_report(path: Path, args: argparse.Namespace) -> BenchmarkReport:
    """Print one run's header, table and notes; return its report."""
    report, trials = run_report(path, threshold=args.threshold, baseline=args.baseline)
    run, view = report.run, report.to_dict()
    if run.has_header:
        print(f"{run.task} on suite {run.suite_name} ({run.suite_id}), budget {run.budget_s:g} s, seed {run.seed}, "
              f"trial function {run.trial_function}")
        for line in run.config_lines():
            print(line)
    print(markdown_table(view))
    print("\nplan fidelity (executed plans, actions; docs/benchmark.md):")
    print(fidelity_table(view))
    unsolved = unsolved_scenes(view["scenes"])
    if unsolved:
        print(f"scenes no method solved ({len(unsolved)} of {len(report.scenes.rows)}): {', '.join(unsolved)}")
    if not report.baseline:
        print(f"(no paired tests: baseline {args.baseline!r} is not in this run)")
    for method, n in report.incomplete.items():
        print(f"note: {method} has {n} of {run.n_scenes} scenes finished (run incomplete)")
    if report.duplicates_dropped:
        print(f"note: {report.duplicates_dropped} duplicate trial(s) ignored (first kept)")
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
    views = [r.to_dict() for r in reports]
    result: dict = views[0]
    if len(reports) > 1:
        trend = budget_trend(views)
        print(f"\nsuccess (scenes) by budget, {trend['task']}:")
        print(trend_table(trend))
        result = {"runs": views, "trend": trend}
        if args.trend_plot:
            plot_trend(trend, args.trend_plot)
            print(f"wrote {args.trend_plot}")
    if args.json:
        atomic_write_text(args.json, json.dumps(result, indent=1) + "\n")
        print(f"wrote {args.json}")
    run = reports[0].run
    if args.plot:
        title = f"{run.task or ''} success versus goal threshold".strip()
        plot_success_curves(views[0], args.plot, title=title)
        print(f"wrote {args.plot}")
    if args.time_plot:
        plot_time_to_success(views[0], args.time_plot, title=f"{run.task or ''} time to success".strip(),
                             clock=run.budget_clock, budget_s=run.budget_s)
        print(f"wrote {args.time_plot}")
    if args.scene_csv:
        write_scene_csv(views[0]["scenes"], args.scene_csv)
        print(f"wrote {args.scene_csv} ({len(reports[0].scenes.rows)} scenes)")
    if args.html or args.csv or args.ompl_log:
        from rope_planning.cli.report_exports import write_exports

        write_exports(args.runs[0], reports[0], args.html, args.csv, args.ompl_log)
    return 0
