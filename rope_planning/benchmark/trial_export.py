"""Per-trial views of a benchmark run: flat rows (CSV), an OMPL benchmark log (Planner Arena), and
the executed states of a trial re-simulated from its recorded actions.

Re-simulation is exact: a trial's record holds every action the simulator executed
(`executed_actions`, recovery actions included, in order) and its seed, the simulator is
deterministic, so stepping a fresh `RopeEnv` of the trial's scene through them reproduces the
executed states (`replay_trial` reports the difference to the recorded final distance, 0 in tests).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rope_planning.atomic_files import atomic_output, atomic_write_text
from rope_planning.benchmark.plan_fidelity import trial_fidelity
from rope_planning.benchmark.report import SUCCESS_THRESHOLD, open_run
from rope_planning.benchmark.trial_entry import count, read_entries
from rope_planning.errors import RopePlanningError

# CSV columns, in order: identity, outcome, effort, plan fidelity (plan_fidelity.py; empty: not in a
# format-1 record); distances in m, times in s
CSV_COLUMNS = ("scene", "method", "task", "seed", "budget_s", "success", "stop_reason", "initial_distance_m",
               "final_distance_m", "time_s", "planning_time_s", "execution_time_s", "attempts", "recoveries",
               "executed_actions", "unstable_steps", "max_grasp_force_n", "executed_plans", "predicted_to_reach",
               "predicted_to_reach_missed", "contact_actions", "overstretch_actions", "record_format", "worker",
               "finished", "scene_file")


def run_entries(path: str | Path) -> tuple[list[dict[str, Any]], dict[str, Any], Path]:
    """(entries {"scene", "method", "record", ...} in file order, first of each (scene, method) pair
    kept; the run manifest or {}; the trials file) of a run folder or a trials .jsonl file."""
    file, manifest = open_run(path)
    entries, seen = [], set()
    for entry in read_entries(file):
        key = (entry["scene"], entry["method"])
        if key not in seen:
            seen.add(key)
            entries.append(entry)
    return entries, manifest, file


def trial_row(entry: dict[str, Any]) -> dict[str, Any]:
    """One CSV row (keys = CSV_COLUMNS) of a trials-file entry."""
    r = entry["record"]
    f = trial_fidelity(r)
    tol = SUCCESS_THRESHOLD if f.goal_tolerance is None else f.goal_tolerance
    reach = [true for pred, true in f.plans if pred <= tol]
    return {
        "scene": entry["scene"],
        "method": entry["method"],
        "task": entry.get("task", r.get("task")), "seed": entry.get("seed", r.get("seed")),
        "budget_s": entry.get("budget_s", r.get("budget_s")), "success": bool(r.get("success")),
        "stop_reason": r.get("stop_reason"), "initial_distance_m": r.get("initial_distance"),
        "final_distance_m": r.get("final_distance"), "time_s": r.get("time_spent", entry.get("wall_s")),
        "planning_time_s": r.get("planning_time"), "execution_time_s": r.get("execution_time"),
        "attempts": count(r, "attempts"),
        "recoveries": count(r, "recoveries"),
        "executed_actions": len(r.get("executed_actions") or []), "unstable_steps": r.get("unstable_steps"),
        "max_grasp_force_n": r.get("max_grasp_force"), "executed_plans": len(f.plans),
        "predicted_to_reach": len(reach), "predicted_to_reach_missed": sum(not true <= tol for true in reach),
        "contact_actions": f.contacts, "overstretch_actions": f.overstretch,
        "record_format": r.get("record_format", 1), "worker": entry.get("worker"),
        "finished": entry.get("finished"), "scene_file": r.get("scene_file"),
    }


def write_csv(rows: list[dict[str, Any]], out: str | Path) -> None:
    """One line per trial, columns CSV_COLUMNS (distances m, times s, force N)."""
    with atomic_output(out, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)


def write_ompl_log(rows: list[dict[str, Any]], manifest: dict[str, Any], out: str | Path) -> None:
    """OMPL's benchmark log format (what `ompl_benchmark_statistics.py` turns into a Planner Arena
    database): one "experiment" per run, one "planner" per method, one run per trial (scene)."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    props = [("solved", "BOOLEAN"), ("time", "REAL"), ("final_distance", "REAL"), ("initial_distance", "REAL"),
             ("planning_time", "REAL"), ("attempts", "INTEGER"), ("recoveries", "INTEGER")]
    budget = float(manifest.get("budget_s") or max((r["budget_s"] or 0 for r in rows), default=0))
    started = str(manifest.get("created") or (rows[0]["finished"] if rows else "") or "unknown")
    lines = [f"rope_planning version {manifest.get('package_version', 'unknown')}",
             f"Experiment {(manifest.get('suite_name') or 'rope_planning').replace(' ', '_')}",
             f"Running on {rows[0]['worker'].split(':')[0] if rows and rows[0]['worker'] else 'unknown'}",
             f"Starting at {started}",
             "<<<|", f"task {manifest.get('task')}, suite {manifest.get('suite')} ({manifest.get('suite_id')}), "
             f"trial function {manifest.get('trial_function')}", "|>>>",
             f"{manifest.get('seed', 0)} is the random seed", f"{budget:g} seconds per run", "0 MB per run",
             f"{len({r['scene'] for r in rows})} runs per planner",
             f"{sum(float(r['time_s'] or 0) for r in rows):g} seconds spent to collect the data",
             "0 enum types", f"{len(methods)} planners"]
    for method in methods:
        trials = [r for r in rows if r["method"] == method]
        lines += [method.replace(" ", "_"), "0 common properties", f"{len(props)} properties for each run"]
        lines += [f"{name} {kind}" for name, kind in props]
        lines.append(f"{len(trials)} runs")
        for r in trials:
            values = [int(r["success"]), r["time_s"], r["final_distance_m"], r["initial_distance_m"],
                      r["planning_time_s"], r["attempts"], r["recoveries"]]
            lines.append("".join(("nan" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v}")
                                 + "; " for v in values))
        lines.append(".")
    atomic_write_text(out, "\n".join(lines) + "\n")


def trial_scene_file(entry: dict[str, Any], manifest: dict[str, Any], run_file: Path) -> Path:
    """The scene file of a trial: the recorded path, else `<suite>/<scene>.json` of the manifest's
    suite, else `<scene>.json` next to the trials file."""
    record = entry["record"]
    name = f"{entry['scene']}.json"
    for candidate in (record.get("scene_file"), manifest.get("suite") and Path(manifest["suite"]) / name,
                      run_file.parent / name):
        if candidate and Path(candidate).is_file():
            return Path(candidate)
    raise RopePlanningError(f"scene file of trial {entry.get('scene')}/{entry.get('method')} not found "
                            f"(recorded {record.get('scene_file')})")


@dataclass
class Replay:
    """A trial re-simulated: its task, scene and executed states [T + 1, S] (m)."""

    task: Any
    scene: Any
    states: np.ndarray
    distance_error: float  # |re-simulated - recorded final distance| (m); 0 when exact


def replay_trial(entry: dict[str, Any], scene_file: Path) -> Replay:
    """Step a fresh simulator of the trial's scene through its recorded actions (see module docstring)."""
    from rope_planning.scenes import Scene
    from rope_planning.sim import RopeEnv

    record = entry["record"]
    scene = Scene.load(scene_file)
    task = scene.make_task()
    env = RopeEnv(task, scene)
    state, _ = env.reset(seed=record.get("seed"))
    states = [state.copy()]
    for action in record.get("executed_actions") or []:
        state, *_ = env.step(np.asarray(action, dtype=float))
        states.append(state.copy())
    recorded = record.get("final_distance")
    error = abs(float(task.goal_distance(states[-1], scene.goal)) - float(recorded)) \
        if recorded is not None and math.isfinite(float(recorded)) else float("nan")
    return Replay(task, scene, np.stack(states), error)
