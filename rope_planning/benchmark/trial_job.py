"""What a benchmark worker runs: a `TrialJob` (one trial) inside a `WorkerJob` (the trial function and
where to leave the running note), and `execute_trial`, the worker side of benchmark/runner.py.

A worker writes `<running_dir>/<pid>.json` naming its trial while it runs and removes it when the trial
returns or raises, so a process that dies leaves it behind, naming the trial (`RunningNotes`).
"""

from __future__ import annotations

import dataclasses
import json
import os
import socket
import tempfile
import time
import traceback
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rope_planning.atomic_files import atomic_write_text
from rope_planning.benchmark.run_header import now as _now
from rope_planning.benchmark.trial_functions import TrialFunction

if TYPE_CHECKING:  # the planner is imported where trials are planned, so `report` starts without it
    from rope_planning.planning.trial_spec import TrialSpec


@dataclasses.dataclass(frozen=True)
class TrialJob:
    """One trial to run: its scene (`scene_json` travels along so a cluster node needs no shared
    filesystem) and its `TrialSpec` (method, budget, the scene's trial seed, the run's planner config)."""

    task: str
    scene_id: str
    scene_path: str
    scene_json: str
    spec: TrialSpec

    @property
    def key(self) -> tuple[str, str]:
        return self.scene_id, self.spec.method


@dataclasses.dataclass(frozen=True)
class WorkerJob:
    """What one worker call gets: the trial function, the trial and the folder for its running note
    (None, or a folder the worker cannot reach: no note)."""

    fn: TrialFunction
    trial: TrialJob
    running_dir: str | None = None


def execute_trial(job: WorkerJob) -> dict[str, Any]:
    """Worker side: run one trial; never raises, so one bad trial cannot stop the others -> {"ok": True,
    "record", "wall_s", "worker"} or {"ok": False, "error", "traceback", "wall_s", "worker"}."""
    note = _note_running(job.running_dir, job.trial)
    try:
        return _execute(job.fn, job.trial)
    finally:
        if note is not None:
            note.unlink(missing_ok=True)


def _note_running(running_dir: str | None, job: TrialJob) -> Path | None:
    """Leave `<running_dir>/<pid>.json` naming the trial (skipped where the folder is not reachable,
    e.g. on another cluster node)."""
    if not running_dir or not os.path.isdir(running_dir):
        return None
    note = Path(running_dir) / f"{os.getpid()}.json"
    try:
        atomic_write_text(note, json.dumps({"scene": job.scene_id, "method": job.spec.method, "seed": job.spec.seed,
                                            "scene_path": job.scene_path, "started": _now()}))
    except OSError:
        return None
    return note


def _execute(fn: TrialFunction, job: TrialJob) -> dict[str, Any]:
    scene_path = job.scene_path
    if not Path(scene_path).exists():  # a cluster node without the suite folder
        scene_path = os.path.join(tempfile.mkdtemp(prefix="rope_scene_"), f"{job.scene_id}.json")
        atomic_write_text(scene_path, job.scene_json)
    where = f"{socket.gethostname()}:{os.getpid()}"
    t0 = time.perf_counter()
    try:
        record = _jsonable(fn.run_spec(job.task, scene_path, job.spec))
        json.dumps(record)
    except Exception as e:  # noqa: BLE001 - reported per trial, the run goes on
        return {
            "ok": False,
            "error": f"{type(e).__name__}: {e}",
            "traceback": traceback.format_exc(),
            "wall_s": time.perf_counter() - t0,
            "worker": where,
        }
    return {"ok": True, "record": record, "wall_s": time.perf_counter() - t0, "worker": where}


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _jsonable(dataclasses.asdict(value))
    return value
