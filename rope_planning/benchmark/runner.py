"""Run every (scene, method) trial of a suite once, in parallel, resumably.

A run folder holds::

    run.json       the run header: what was asked (task, suite id, methods, budget, budget clock,
                   seed, trial function and its full config, package version) + one entry per session
    trials.jsonl   one line per finished trial (see `TrialLog`), the only results file; under the
                   extensions budget clock its lines hold no wall time, worker or date, so two runs
                   of the same settings write the same file, byte for byte (workers 1)
    errors.jsonl   trials whose function raised or whose worker process died; not finished, they
                   rerun on resume
    .running/      one note per trial in flight (`<pid>.json`), so a worker that dies names its trial
    .lock          held while a run writes, so two runs never share a folder

Resuming is running the same command again: trials already in trials.jsonl are skipped, the rest
run. Methods and scenes may be added on resume; the other settings may not change (that would mix
incomparable trials in one table, see `run_header`), and a folder with trials but no header is
refused. A worker process that dies (segfault, os._exit, out-of-memory kill) is named with its trial
(scene file, method, seed) in errors.jsonl and on stderr; the run goes on with a fresh pool.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import signal
import socket
import time
import traceback
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from tqdm import tqdm

from rope_planning.benchmark.run_header import RUN_MANIFEST, merge_header, write_header  # noqa: F401 (re-exported)
from rope_planning.benchmark.run_header import now as _now
from rope_planning.benchmark.suites import Suite
from rope_planning.benchmark.trial_functions import (TrialFunction, describe_trial_function, run_trial_function,
                                                     trial_budget_clock, trial_planner_config)
from rope_planning.atomic_files import atomic_write_text
from rope_planning.benchmark.trial_log import TrialLog
from rope_planning.errors import RopePlanningError
from rope_planning.parallel import BackendConfig, WorkerDied
from rope_planning.run_folders import BENCHMARK_RUN, claim_output_folder, locked

if TYPE_CHECKING:  # the planner is imported where trials are planned, so `report` starts without it
    from rope_planning.planning.config import PlannerConfig
    from rope_planning.planning.trial_spec import TrialSpec

TRIALS_FILE = "trials.jsonl"
ERRORS_FILE = "errors.jsonl"
RUNNING_DIR = ".running"

log = logging.getLogger(__name__)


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


@dataclasses.dataclass
class RunSummary:
    out: Path
    total: int  # trials the run asks for
    already_done: int  # found finished at start
    finished: int  # newly finished now
    errors: int  # raised this time (will rerun on resume)
    wall_s: float


def trial_seed(seed: int, scene_index: int) -> int:
    """The seed of every method's trial on scene `scene_index`: methods share it (paired comparison)."""
    return int(np.random.SeedSequence([seed, scene_index]).generate_state(1)[0] & 0x7FFFFFFF)


def plan_trials(suite: Suite, methods: Sequence[str], budget_s: float, seed: int, max_scenes: int | None = None,
                config: PlannerConfig | None = None) -> list[TrialJob]:
    """All (scene, method) trials, scene-major, so a partial run covers whole scenes first; each with
    the run's `budget_s` and `config` and the scene's `trial_seed`."""
    from rope_planning.planning.config import PlannerConfig
    from rope_planning.planning.trial_spec import TrialSpec

    n = len(suite) if max_scenes is None else min(max_scenes, len(suite))
    config = config or PlannerConfig()
    jobs = []
    for i in range(n):
        path = suite.scene_files[i]
        text = path.read_text()
        for method in methods:
            jobs.append(TrialJob(task=suite.task, scene_id=suite.scene_ids[i], scene_path=str(path.resolve()),
                                 scene_json=text, spec=TrialSpec(method, float(budget_s), trial_seed(seed, i), config)))
    return jobs


def own_trials(entries: list[dict[str, Any]], file: Path, header: dict[str, Any],
               scene_ids: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """The entries of a run's trials file that the run itself wrote: those of its task, budget and
    trial seeds (`trial_seed` of its seed and a scene's index; with `scene_ids`, the suite's scenes in
    order: only those scenes, each with its own seed). Lines of another task or suite (appended by
    hand, or by an edited shared folder) are left out, and a warning says how many.
    `header`: the run.json (task, budget_s, seed, n_scenes); {} keeps every entry."""
    header = header if isinstance(header, dict) else {}
    task, budget, seed, n = (header.get(k) for k in ("task", "budget_s", "seed", "n_scenes"))
    by_scene = {s: trial_seed(seed, i) for i, s in enumerate(scene_ids)} \
        if type(seed) is int and scene_ids is not None else None
    any_scene = {trial_seed(seed, i) for i in range(min(n, 100_000))} if type(seed) is int and type(n) is int \
        else None

    def foreign(e: dict[str, Any]) -> str | None:
        scene, trial = e.get("scene"), e.get("seed")
        if task is not None and "task" in e and e["task"] != task:
            return f"of task {str(e['task'])[:40]!r}"
        if by_scene is not None and (not isinstance(scene, str) or scene not in by_scene):
            return "of scenes not in the suite"
        seeds = {by_scene[scene]} if by_scene is not None else any_scene
        if seeds is not None and "seed" in e and (type(trial) is not int or trial not in seeds):
            return "with another scene seed"
        if budget is not None and "budget_s" in e and e["budget_s"] != budget:
            return "with another budget"
        return None

    why = Counter(r for r in map(foreign, entries) if r)
    if why:
        log.warning("%s: ignored %d trials of another task or suite (%s)", file, sum(why.values()),
                    ", ".join(f"{count} {reason}" for reason, count in why.items()))
    return [e for e in entries if foreign(e) is None]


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


def _note_running(running_dir: str | None, job: TrialJob) -> Path | None:
    """Worker side: leave `<running_dir>/<pid>.json` naming the trial (skipped where the folder is not
    reachable, e.g. on another cluster node)."""
    if not running_dir or not os.path.isdir(running_dir):
        return None
    note = Path(running_dir) / f"{os.getpid()}.json"
    try:
        atomic_write_text(note, json.dumps({"scene": job.scene_id, "method": job.spec.method, "seed": job.spec.seed,
                                            "scene_path": job.scene_path, "started": _now()}))
    except OSError:
        return None
    return note


def execute_trial(job: tuple[Any, ...]) -> dict[str, Any]:
    """Worker side: run one trial; never raises, so one bad trial cannot stop the others.

    `job`: (trial function, TrialJob[, folder for the running note]). The note is removed when the
    trial returns or raises; a process that dies leaves it behind, naming the trial."""
    fn, trial = job[:2]
    note = _note_running(job[2] if len(job) > 2 else None, trial)
    try:
        return _execute(fn, trial)
    finally:
        if note is not None:
            note.unlink(missing_ok=True)


def _execute(fn: TrialFunction, job: TrialJob) -> dict[str, Any]:
    scene_path = job.scene_path
    if not Path(scene_path).exists():  # a cluster node without the suite folder
        import tempfile

        scene_path = os.path.join(tempfile.mkdtemp(prefix="rope_scene_"), f"{job.scene_id}.json")
        atomic_write_text(scene_path, job.scene_json)
    where = f"{socket.gethostname()}:{os.getpid()}"
    t0 = time.perf_counter()
    try:
        record = _jsonable(run_trial_function(fn, job.task, scene_path, job.spec))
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


def _how_it_died(code: int | None) -> str:
    if code is None:
        return "exit status unknown"
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"{name}, e.g. out of memory" if -code == signal.SIGKILL else name
    return f"exit code {code}"


def _read_notes(running: Path) -> dict[int, dict[str, Any]]:
    notes = {}
    for f in running.glob("*.json"):
        try:
            notes[int(f.stem)] = json.loads(f.read_text())
        except (ValueError, OSError):
            continue
    return notes


def _clear_notes(running: Path) -> None:
    for f in running.glob("*.json"):
        f.unlink(missing_ok=True)


def _report_stale_notes(out: Path, running: Path) -> None:
    """Notes left by an earlier session that ended abruptly (killed, or a trial that crashed the
    command itself with one worker): say which trials were running, then start clean."""
    for note in _read_notes(running).values():
        log.warning("%s: the previous session ended while running scene %s (%s) method %s seed %s; it runs again",
                    out, note.get("scene"), note.get("scene_path"), note.get("method"), note.get("seed"))
    _clear_notes(running)


def run_benchmark(
    suite: Suite,
    methods: Sequence[str],
    out: str | Path,
    trial_fn: TrialFunction,
    trial_function_name: str,
    budget_s: float = 180.0,
    seed: int = 0,
    backend: BackendConfig | None = None,
    max_scenes: int | None = None,
    progress: bool = True,
) -> RunSummary:
    """Run the missing trials of (suite x methods) into `out`; see the module docstring.

    Every trial is a `TrialSpec`: the method, `budget_s`, the scene's seed (`trial_seed(seed, i)`) and
    the trial function's planner config (`trial_planner_config`). `backend`: where the trials run
    (default: in this process); its `fresh_process` runs each in a new worker process.
    """
    backend = backend or BackendConfig()
    if not methods:
        raise RopePlanningError("no methods given")
    if len(set(methods)) != len(methods):
        raise RopePlanningError("a method is listed twice")
    if not budget_s >= 0 or budget_s == float("inf"):
        raise RopePlanningError(f"budget must be a finite number of seconds >= 0, got {budget_s}")
    out = Path(out)
    claim_output_folder(out, BENCHMARK_RUN)  # before anything is created: a refused folder stays as it was
    jobs = plan_trials(suite, methods, budget_s, seed, max_scenes, trial_planner_config(trial_fn))
    asked = {
        "task": suite.task,
        "suite": str(suite.path.resolve()),
        "suite_name": suite.name,
        "suite_id": suite.suite_id,
        "methods": list(methods),
        "n_scenes": len(jobs) // len(methods),
        "budget_s": float(budget_s),
        "budget_clock": trial_budget_clock(trial_fn),
        "seed": seed,
        "trial_function": trial_function_name,
        "trial_config": describe_trial_function(trial_fn, suite.task),
    }
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with locked(out, "benchmark run"):
        manifest = merge_header(out, asked, (TRIALS_FILE, ERRORS_FILE))
        log_, errors = TrialLog(out / TRIALS_FILE), TrialLog(out / ERRORS_FILE)
        log_.repair()
        errors.repair()
        running = out / RUNNING_DIR
        running.mkdir(exist_ok=True)
        _report_stale_notes(out, running)
        own = own_trials(log_.read(), log_.path, manifest, suite.scene_ids)
        done = {(e["scene"], e["method"]) for e in own}
        todo = [s for s in jobs if s.key not in done]
        session = {
            "started": _now(),
            "backend": backend.backend,
            "workers": backend.workers,
            "fresh_process": backend.fresh_process,
            "host": socket.gethostname(),
            "to_run": len(todo),
            "skipped_scenes": [{"file": f, "error": why} for f, why in suite.skipped],  # failed validation
        }
        manifest["sessions"].append(session)
        write_header(out, manifest)
        counts = {"finished": 0, "failed": 0, "died": 0}
        deterministic = asked["budget_clock"] == "extensions"  # trial lines without wall time, worker, date
        bar = tqdm(
            total=len(jobs),
            initial=len(jobs) - len(todo),
            unit="trial",
            disable=not progress,
            desc=f"{suite.task} benchmark",
            dynamic_ncols=True,
        )
        try:
            pending = todo
            while pending:
                handled: set[tuple[str, str]] = set()
                try:
                    work = [(trial_fn, s, str(running)) for s in pending]
                    for (_, job, _), result in backend.imap(execute_trial, work):
                        handled.add(job.key)
                        _record(job, result, log_, errors, counts, bar, deterministic)
                    pending = []
                except WorkerDied as e:
                    dead = _dead_trials(out, running, e, pending, errors, counts)
                    handled |= dead
                    pending = [s for s in pending if s.key not in handled]
                    _clear_notes(running)
        finally:
            bar.close()
            session.update(finished=_now(), new_trials=counts["finished"], errors=counts["failed"],
                           workers_died=counts["died"])
            write_header(out, manifest)
    return RunSummary(
        out=out,
        total=len(jobs),
        already_done=len(jobs) - len(todo),
        finished=counts["finished"],
        errors=counts["failed"],
        wall_s=time.perf_counter() - t0,
    )


def _entry(job: TrialJob, wall_s: float, worker: str) -> dict[str, Any]:
    return {"scene": job.scene_id, "method": job.spec.method, "task": job.task, "seed": job.spec.seed,
            "budget_s": job.spec.budget_s, "wall_s": round(wall_s, 6), "worker": worker, "finished": _now()}


def _record(job: TrialJob, result: dict[str, Any], log_: TrialLog, errors: TrialLog, counts: dict[str, int],
            bar: Any, deterministic: bool = False) -> None:
    """Append a finished trial to trials.jsonl (`deterministic`: without wall time, worker and date, so
    the line depends on the trial alone) or a failed one to errors.jsonl."""
    entry = _entry(job, result["wall_s"], result["worker"])
    if result["ok"]:
        if deterministic:
            entry = {k: v for k, v in entry.items() if k not in ("wall_s", "worker", "finished")}
        log_.append({**entry, "record": result["record"]})
        counts["finished"] += 1
        bar.update(1)
    else:
        errors.append({**entry, "error": result["error"], "traceback": result["traceback"]})
        counts["failed"] += 1
        bar.set_postfix(errors=counts["failed"])


def _dead_trials(out: Path, running: Path, died: WorkerDied, pending: list[TrialJob], errors: TrialLog,
                 counts: dict[str, int]) -> set[tuple[str, str]]:
    """Name (stderr, errors.jsonl) the trials whose worker process died; -> their keys. Refuses to go
    on, in one line, when no trial can be named (the pool would break again on the same trial)."""
    notes = _read_notes(running)
    by_key = {s.key: s for s in pending}
    named: set[tuple[str, str]] = set()
    for pid, code in died.exit_codes.items():
        note = notes.get(pid)
        job = by_key.get((note.get("scene"), note.get("method"))) if note else None
        if job is None:
            continue
        how = _how_it_died(code)
        errors.append({**_entry(job, 0.0, f"{socket.gethostname()}:{pid}"), "worker_died": True, "exit_code": code,
                       "error": f"worker process died ({how}) while running this trial", "traceback": ""})
        log.warning("rope-planning benchmark: a worker process died (%s) running scene %s (%s), method %s, "
                    "seed %d; recorded in %s, the run goes on", how, job.scene_id, job.scene_path, job.spec.method,
                    job.spec.seed, out / ERRORS_FILE)
        named.add(job.key)
        counts["failed"] += 1
        counts["died"] += 1
    if not named:
        codes = ", ".join(_how_it_died(c) for c in died.exit_codes.values()) or "no exit status"
        raise RopePlanningError(f"a worker process died ({codes}) and the trial it ran cannot be named; "
                                f"{counts['finished']} trials finished this session are kept in "
                                f"{out / TRIALS_FILE}; rerun to resume") from None
    return named
