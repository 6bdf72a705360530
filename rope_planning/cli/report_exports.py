"""`rope-planning report --html / --csv / --ompl-log`: the browsable page, per-trial CSV and an OMPL
benchmark log of one run (assembled here; the page itself is `viz.report_html`)."""

from __future__ import annotations

import sys
from collections.abc import Callable
import tempfile
from pathlib import Path
from typing import Any

from rope_planning.atomic_files import atomic_write_text
from rope_planning.benchmark.report import plot_success_curves
from rope_planning.benchmark.report_model import BenchmarkReport, RunHeader
from rope_planning.benchmark.time_to_success import plot_time_to_success
from rope_planning.benchmark.trial_export import (
    replay_trial,
    run_entries,
    trial_row,
    trial_scene_file,
    write_csv,
    write_ompl_log,
)
from rope_planning.errors import RopePlanningError

REPLAY_TOLERANCE = 1e-6  # m: a re-simulated final distance further than this from the record is noted


def _plot_svg(report: dict[str, Any], title: str, plot: Callable[..., None] = plot_success_curves,
              **kwargs: Any) -> str:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "plot.svg"
        plot(report, path, title=title, **kwargs)
        text = path.read_text()
    return text[text.index("<svg"):]  # drop the XML prolog and DOCTYPE: the SVG goes inline


def write_exports(path: Path, report: BenchmarkReport, html_out: Path | None, csv_out: Path | None,
                  ompl_out: Path | None, quiet: bool = False) -> None:
    """Write the requested exports of run `path` (whose `report` is already built)."""
    entries, manifest, run_file = run_entries(path)
    rows = [trial_row(e) for e in entries]
    if csv_out:
        write_csv(rows, csv_out)
        print(f"wrote {csv_out} ({len(rows)} trials)")
    if ompl_out:
        write_ompl_log(rows, manifest, ompl_out)
        print(f"wrote {ompl_out} (OMPL benchmark log: ompl_benchmark_statistics.py {ompl_out} -d run.db, "
              "then open run.db in Planner Arena)")
    if not html_out:
        return
    from rope_planning.viz.report_html import replay_commands, report_page

    replays: list[list[str] | None] = []
    notes: list[str] = []
    for i, entry in enumerate(entries):
        if not quiet:
            print(f"\rreplaying trial {i + 1}/{len(entries)}", end="", file=sys.stderr, flush=True)
        try:
            replay = replay_trial(entry, trial_scene_file(entry, manifest, run_file))
        except RopePlanningError as e:
            replays.append(None)
            notes.append(f"no replay: {e}")
            continue
        replays.append(replay_commands(replay.task, replay.scene, replay.states))
        notes.append("" if not replay.distance_error > REPLAY_TOLERANCE else
                     f"re-simulated final distance differs from the record by {replay.distance_error:.2g} m")
    if entries and not quiet:
        print(file=sys.stderr)
    run, view = report.run or RunHeader(str(path)), report.to_dict()
    task = run.task or (rows[0]["task"] if rows else "")
    header = (f"{task} on suite {run.suite_name} ({run.suite_id}), budget {run.budget_s} s, "
              f"seed {run.seed}, trial function {run.trial_function}; {len(rows)} trials; run {path}")
    page = report_page(f"rope_planning benchmark: {task} {run.suite_name or ''}".strip(), header, view,
                       rows, replays, notes, _plot_svg(view, f"{task} success versus goal threshold"),
                       _plot_svg(view, f"{task} time to success", plot_time_to_success,
                                 clock=run.budget_clock, budget_s=run.budget_s))
    html_out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(html_out, page)
    shown = sum(r is not None for r in replays)
    print(f"wrote {html_out} ({len(page) / 1e6:.1f} MB, {shown} of {len(rows)} trials with a replay)")
