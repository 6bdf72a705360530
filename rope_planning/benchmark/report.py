"""Summarise a benchmark run: per-method table, paired tests against a baseline, success curves, the
plan-fidelity figures (benchmark/plan_fidelity.py), time to success and the per-scene table, into a
`BenchmarkReport` (report_model.py) with the run's header. The renderers here and beside it (tables,
plots, the HTML page) read its JSON view, `BenchmarkReport.to_dict()`, which is what report.json holds."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rope_planning.benchmark.plan_fidelity import TrialFidelity, summarize_fidelity, trial_fidelity
from rope_planning.benchmark.report_model import (BenchmarkReport, MethodSummary, RunHeader, SceneTable, SuccessCurve,
                                                  SuccessTimes, won_lost_header)
from rope_planning.atomic_files import atomic_save
from rope_planning.benchmark.runner import RUN_MANIFEST, TRIALS_FILE, own_trials
from rope_planning.benchmark.scene_table import scene_table
from rope_planning.benchmark.statistics import compare_paired, success_curve, wilson_interval
from rope_planning.benchmark.time_to_success import success_times
from rope_planning.benchmark.trial_entry import count, entry_record
from rope_planning.benchmark.trial_log import TrialLog
from rope_planning.errors import RopePlanningError
from rope_planning.previews import preview
from rope_planning.tasks.base import Task

SUCCESS_THRESHOLD = Task.goal_tolerance  # m, the tasks' goal tolerance
CURVE_THRESHOLDS = np.round(np.linspace(0.0, 0.25, 251), 4)  # m
DEFAULT_BASELINE = "no-classifier"


@dataclasses.dataclass
class Trial:
    scene: str
    method: str
    final_distance: float  # m
    time_s: float
    attempts: int
    recoveries: int
    dropped: bool = False  # stop reason "dropped": a failure whatever the distance (final_distance inf)
    fidelity: TrialFidelity | None = None  # plans, contacts, overstretch (None: not a planner record)


def _number(record: dict[str, Any], key: str, where: str, default: Any = None) -> float:
    """`record[key]` as a float (None: `default`), or one line naming the line and field."""
    value = record.get(key, default)
    if value is None:
        return float("nan")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RopePlanningError(f"{where}: {key} must be a number, got {preview(value)}")
    return float(value)


def _trial(entry: dict[str, Any], where: str, line: str | None = None) -> Trial:
    """One results line (benchmark/trial_entry.py: {"scene", "method", ..., "record": TrialRecord dict}).

    Time is the record's ``time_spent`` (seconds of its budget clock, null under an extensions budget:
    NaN here), else the worker's wall time; a missing or NaN final distance counts as a failure, and
    so does a dropped rope (its distance counts as inf). `where` names the entry for the old-format
    message, `line` (default `where`) the file and line for a field that is missing or of the wrong type.
    """
    record = entry_record(entry, where)
    line = line or where
    if not isinstance(record, dict):
        raise RopePlanningError(f"{line}: record must be a JSON object, got {preview(record)}")
    for key, holder in (("scene", entry), ("method", entry), ("final_distance", record)):
        if key not in holder:
            raise RopePlanningError(f"{line}: the trial has no {key}")
    dropped = record.get("stop_reason") == "dropped"
    distance = float("inf") if record["final_distance"] is None or dropped else \
        _number(record, "final_distance", line)
    time_key = "time_spent" if "time_spent" in record else "wall_s"
    time_s = _number(record if time_key == "time_spent" else entry, time_key, line)
    counts = {}
    for key in ("attempts", "recoveries"):
        try:
            counts[key] = count(record, key)
        except (TypeError, ValueError):
            shown = record.get(f"n_{key}", record.get(key))
            raise RopePlanningError(f"{line}: n_{key} must be a whole number, got {preview(shown)}") from None
    try:
        fidelity = trial_fidelity(record)
    except (KeyError, TypeError, ValueError, AttributeError):
        raise RopePlanningError(f"{line}: the trial's attempts, obstacle_contacts, goal_tolerance or "
                                f"overstretch_steps are not of their recorded types") from None
    return Trial(scene=str(entry["scene"]), method=str(entry["method"]),
                 final_distance=distance,
                 time_s=time_s, attempts=counts["attempts"], recoveries=counts["recoveries"], dropped=dropped,
                 fidelity=fidelity)


def open_run(path: str | Path) -> tuple[Path, dict[str, Any]]:
    """(the trials file, the run manifest or {}) of a run folder or a trials .jsonl file."""
    path = Path(path)
    file = path / TRIALS_FILE if path.is_dir() else path
    if not file.exists():
        raise RopePlanningError(f"no results at {file}")
    manifest_path = file.parent / RUN_MANIFEST
    return file, json.loads(manifest_path.read_text()) if manifest_path.exists() else {}


def load_trials(path: str | Path) -> tuple[list[Trial], dict[str, Any], int]:
    """Trials from a run folder (or a trials .jsonl file), its manifest ({} if none) and duplicates dropped.

    A (scene, method) pair that occurs twice keeps its first trial.
    """
    file, manifest = open_run(path)
    numbered = TrialLog(file).read_numbered()
    line_of = {id(entry): n for n, entry in numbered}
    trials, seen, duplicates = [], set(), 0
    for i, entry in enumerate(own_trials([e for _, e in numbered], file, manifest), start=1):
        trial = _trial(entry, f"{file} entry {i}", f"{file} line {line_of[id(entry)]}")
        if (trial.scene, trial.method) in seen:
            duplicates += 1
            continue
        seen.add((trial.scene, trial.method))
        trials.append(trial)
    return trials, manifest, duplicates


def summarize_method(method: str, trials: Sequence[Trial], threshold: float = SUCCESS_THRESHOLD) -> MethodSummary:
    dist = np.array([t.final_distance for t in trials], float)
    dist[np.isnan(dist)] = np.inf  # no measured distance: as far as can be
    k = int(np.sum(dist <= threshold))
    lo, hi = wilson_interval(k, len(trials))
    return MethodSummary(
        method=method,
        n=len(trials),
        successes=k,
        success_rate=k / len(trials),
        ci_low=lo,
        ci_high=hi,
        median_final_distance=float(np.median(dist)),
        mean_time_s=_nanmean([t.time_s for t in trials]),
        mean_attempts=float(np.mean([t.attempts for t in trials])),
        mean_recoveries=float(np.mean([t.recoveries for t in trials])),
        drops=sum(t.dropped for t in trials),
    )


def _nanmean(values: Sequence[float]) -> float:
    """Mean of the finite values; NaN when none (times of an extensions budget)."""
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


def run_report(path: str | Path, threshold: float = SUCCESS_THRESHOLD,
               baseline: str = DEFAULT_BASELINE) -> tuple[BenchmarkReport, list[Trial]]:
    """The report of a run folder (or a trials .jsonl file, with or without a run.json beside it),
    headed by its run header; and its trials."""
    trials, manifest, duplicates = load_trials(path)
    report = build_report(trials, manifest.get("methods", ()), threshold, baseline,
                          run=RunHeader.from_manifest(path, manifest), duplicates_dropped=duplicates)
    return report, trials


def build_report(
    trials: Sequence[Trial],
    method_order: Sequence[str] = (),
    threshold: float = SUCCESS_THRESHOLD,
    baseline: str = DEFAULT_BASELINE,
    run: RunHeader | None = None,
    duplicates_dropped: int = 0,
) -> BenchmarkReport:
    """Everything `report` prints. `run`: the run's header (its `n_scenes` says which methods are
    incomplete)."""
    if not trials:
        raise RopePlanningError("no finished trials to report")
    by_method: dict[str, list[Trial]] = {}
    for t in trials:
        by_method.setdefault(t.method, []).append(t)
    order = [m for m in method_order if m in by_method] + sorted(m for m in by_method if m not in method_order)
    summaries = [summarize_method(m, by_method[m], threshold) for m in order]
    comparisons = []
    if baseline in by_method:
        base = {t.scene: t for t in by_method[baseline]}
        for m in order:
            if m == baseline:
                continue
            pairs = [(t, base[t.scene]) for t in by_method[m] if t.scene in base]
            if not pairs:
                continue
            dm = np.array([a.final_distance for a, _ in pairs])
            db = np.array([b.final_distance for _, b in pairs])
            comparisons.append(compare_paired(m, baseline, dm <= threshold, db <= threshold, dm, db))
    curves = {m: success_curve([t.final_distance for t in by_method[m]], CURVE_THRESHOLDS).tolist() for m in order}
    expected = run.n_scenes if run is not None else None
    return BenchmarkReport(
        threshold_m=threshold,
        baseline=baseline if baseline in by_method else None,
        methods=summaries,
        comparisons=comparisons,
        curve=SuccessCurve(CURVE_THRESHOLDS.tolist(), curves),
        fidelity=[_fidelity(m, by_method[m], threshold) for m in order],
        time_to_success={m: SuccessTimes(**success_times(by_method[m], threshold)) for m in order},
        scenes=SceneTable(**scene_table(trials, order, threshold)),
        run=run,
        incomplete={s.method: s.n for s in summaries if expected and s.n < expected},
        duplicates_dropped=duplicates_dropped,
    )


def _fidelity(method: str, trials: Sequence[Trial], threshold: float) -> Any:
    return summarize_fidelity(method, [t.fidelity or TrialFidelity([], None, 0, None, None) for t in trials],
                              [t.dropped for t in trials], [t.final_distance <= threshold for t in trials],
                              [t.time_s for t in trials], threshold)


def _p(value: float) -> str:
    return "<0.001" if value < 0.001 else f"{value:.3f}"


def markdown_table(report: dict[str, Any]) -> str:
    """The per-method table of a report's JSON view, one row per method, in GitHub markdown."""
    comps = {c["method"]: c for c in report["comparisons"]}
    base = report["baseline"]
    head = [
        "method",
        "n",
        "success",
        "95 % CI",
        "median final dist (m)",
        "mean time (s)",
        "attempts",
        "recoveries",
        "drops",
    ]
    if base:
        head += [won_lost_header(base), "McNemar p", "Wilcoxon p"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in report["methods"]:
        row = [
            s["method"],
            str(s["n"]),
            f"{100 * s['success_rate']:.0f} %",
            f"{100 * s['ci_low']:.0f}-{100 * s['ci_high']:.0f} %",
            f"{s['median_final_distance']:.3f}",
            f"{s['mean_time_s']:.1f}" if np.isfinite(s["mean_time_s"]) else "—",  # no clock: extensions budget
            f"{s['mean_attempts']:.1f}",
            f"{s['mean_recoveries']:.1f}",
            str(s.get("drops", 0)),
        ]
        if base:
            c = comps.get(s["method"])
            row += (
                [
                    f"{c['only_method']}/{c['only_baseline']} of {c['n_pairs']}",
                    _p(c["mcnemar_p"]),
                    _p(c["wilcoxon_p"]),
                ]
                if c
                else ["—", "—", "—"]
            )
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def plot_success_curves(report: dict[str, Any], path: str | Path, title: str = "") -> None:
    """Success rate versus goal threshold, one line per method, from a report's JSON view; format from
    the suffix (.png, .svg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    if path.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise RopePlanningError(f"plot file must end in .png, .svg or .pdf, got {path.name}")
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    thresholds = np.array(report["curve"]["thresholds_m"])
    for method, values in report["curve"]["success"].items():
        ax.plot(thresholds, 100 * np.array(values), label=method, lw=1.6)
    ax.axvline(report["threshold_m"], color="0.6", ls="--", lw=1)
    ax.set(
        xlabel="goal threshold (m)",
        ylabel="success (%)",
        xlim=(0, thresholds[-1]),
        ylim=(0, 101),
        title=title or "success versus goal threshold",
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_save(path, fig.savefig)
    plt.close(fig)
