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

`run_benchmark` builds a `BenchmarkRequest` (benchmark/run_request.py: what is asked, the trials it
makes) and runs one `BenchmarkRun` session, which owns the logs, the running notes
(benchmark/running_notes.py) and the counts; workers run `execute_trial` (benchmark/trial_job.py).
"""

from __future__ import annotations

import dataclasses
import logging
import socket
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from rope_planning.benchmark.run_header import RUN_MANIFEST, merge_header, write_header  # noqa: F401 (re-exported)
from rope_planning.benchmark.run_header import now as _now
from rope_planning.benchmark.run_request import BenchmarkRequest, plan_trials, trial_seed  # noqa: F401 (re-exported)
from rope_planning.benchmark.running_notes import RunningNotes, how_it_died
from rope_planning.benchmark.suites import Suite
from rope_planning.benchmark.trial_functions import PlainTrialFunction, TrialFunction, as_trial_function
from rope_planning.benchmark.trial_job import TrialJob, WorkerJob, execute_trial  # noqa: F401 (re-exported)
from rope_planning.benchmark.trial_log import TrialLog
from rope_planning.errors import RopePlanningError
from rope_planning.parallel import BackendConfig, WorkerDied
from rope_planning.run_folders import BENCHMARK_RUN, claim_output_folder, locked
from rope_planning.version import provenance

TRIALS_FILE = "trials.jsonl"
ERRORS_FILE = "errors.jsonl"
RUNNING_DIR = ".running"

log = logging.getLogger(__name__)


@dataclasses.dataclass
class RunSummary:
    out: Path
    total: int  # trials the run asks for
    already_done: int  # found finished at start
    finished: int  # newly finished now
    errors: int  # raised this time (will rerun on resume)
    wall_s: float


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


@dataclasses.dataclass(frozen=True)
class BenchmarkOptions:
    """How `run_benchmark` runs beyond which trials: `budget_s` seconds per trial (on the trial function's
    budget clock), the run `seed`, the `backend` (default: in this process; its `fresh_process` runs each
    trial in a new worker process), `max_scenes` (only the suite's first N; None: all) and the progress bar."""

    budget_s: float = 180.0
    seed: int = 0
    backend: BackendConfig | None = None
    max_scenes: int | None = None
    progress: bool = True


def run_benchmark(suite: Suite, methods: Sequence[str], out: str | Path, trial_fn: TrialFunction | PlainTrialFunction,
                  trial_function_name: str, options: BenchmarkOptions | None = None, **keywords: Any) -> RunSummary:
    """Run the missing trials of (suite x methods) into `out`; see the module docstring. `options` (or its
    fields as `keywords`: ``run_benchmark(..., budget_s=30, progress=False)``): see `BenchmarkOptions`.

    Every trial is a `TrialSpec`: the method, `budget_s`, the scene's seed (`trial_seed(seed, i)`) and
    the trial function's `planner_config()` (a plain function is wrapped: `as_trial_function`).
    """
    if options is not None and keywords:
        raise TypeError("run_benchmark takes options or BenchmarkOptions keywords, not both")
    o = options or BenchmarkOptions(**keywords)
    request = BenchmarkRequest(suite, tuple(methods), as_trial_function(trial_fn), trial_function_name, o.budget_s,
                               o.seed, o.max_scenes)
    return BenchmarkRun(request, Path(out), o.backend or BackendConfig(), o.progress).run()


class BenchmarkRun:
    """One session of `request` in run folder `out`: its trial and error logs, running notes, the counts
    of trials finished, failed and whose worker died, and the progress bar."""

    def __init__(self, request: BenchmarkRequest, out: Path, backend: BackendConfig, progress: bool = True):
        self.request, self.out, self.backend, self.progress = request, out, backend, progress
        self.trials, self.errors = TrialLog(out / TRIALS_FILE), TrialLog(out / ERRORS_FILE)
        self.notes = RunningNotes(out, out / RUNNING_DIR)
        self.finished = self.failed = self.died = 0
        self.deterministic = False  # extensions clock: trial lines without wall time, worker, date
        self.bar: Any = None

    def run(self) -> RunSummary:
        """Claim the folder, merge the header, run what is not done yet; see `run_benchmark`."""
        self.request.check()
        claim_output_folder(self.out, BENCHMARK_RUN)  # before anything is created: a refused folder stays as it was
        jobs = self.request.jobs()
        asked = self.request.header(len(jobs))
        self.deterministic = asked["budget_clock"] == "extensions"
        self.out.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        with locked(self.out, "benchmark run"):
            todo = self._session(jobs, asked)
        return RunSummary(out=self.out, total=len(jobs), already_done=len(jobs) - len(todo), finished=self.finished,
                          errors=self.failed, wall_s=time.perf_counter() - t0)

    def _session(self, jobs: list[TrialJob], asked: dict[str, Any]) -> list[TrialJob]:
        """Under the folder's lock: header, logs and notes in order, then the trials not done -> those."""
        manifest = merge_header(self.out, asked, (TRIALS_FILE, ERRORS_FILE))
        self.trials.repair()
        self.errors.repair()
        self.notes.start()
        own = own_trials(self.trials.read(), self.trials.path, manifest, self.request.suite.scene_ids)
        done = {(e["scene"], e["method"]) for e in own}
        todo = [s for s in jobs if s.key not in done]
        backend = self.backend
        session = {
            "started": _now(),
            "backend": backend.backend,
            "workers": backend.workers,
            "fresh_process": backend.fresh_process,
            "host": socket.gethostname(),
            "to_run": len(todo),
            "skipped_scenes": [{"file": f, "error": why} for f, why in self.request.suite.skipped],  # failed validation
            "provenance": provenance(),  # package, git revision, mujoco/ompl/torch versions
        }
        manifest["sessions"].append(session)
        write_header(self.out, manifest)
        self.bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), unit="trial", disable=not self.progress,
                        desc=f"{self.request.suite.task} benchmark", dynamic_ncols=True)
        try:
            self._run_all(todo)
        finally:
            self.bar.close()
            session.update(finished=_now(), new_trials=self.finished, errors=self.failed, workers_died=self.died)
            write_header(self.out, manifest)
        return todo

    def _run_all(self, pending: list[TrialJob]) -> None:
        """Run `pending`; after a worker died, the trials not handled yet again in a fresh pool."""
        while pending:
            handled: set[tuple[str, str]] = set()
            try:
                work = [WorkerJob(self.request.trial_fn, s, str(self.notes.folder)) for s in pending]
                for done, result in self.backend.imap(execute_trial, work):
                    handled.add(done.trial.key)
                    self._record(done.trial, result)
                pending = []
            except WorkerDied as e:
                handled |= self._dead_trials(e, pending)
                pending = [s for s in pending if s.key not in handled]
                self.notes.clear()

    def _record(self, job: TrialJob, result: dict[str, Any]) -> None:
        """Append a finished trial to trials.jsonl (`deterministic`: without wall time, worker and date, so
        the line depends on the trial alone) or a failed one to errors.jsonl."""
        entry = _entry(job, result["wall_s"], result["worker"])
        if result["ok"]:
            if self.deterministic:
                entry = {k: v for k, v in entry.items() if k not in ("wall_s", "worker", "finished")}
            self.trials.append({**entry, "record": result["record"], "provenance": provenance()})
            self.finished += 1
            self.bar.update(1)
        else:
            self.errors.append({**entry, "error": result["error"], "traceback": result["traceback"]})
            self.failed += 1
            self.bar.set_postfix(errors=self.failed)

    def _dead_trials(self, died: WorkerDied, pending: list[TrialJob]) -> set[tuple[str, str]]:
        """Name (stderr, errors.jsonl) the trials whose worker process died; -> their keys. Refuses to go
        on, in one line, when no trial can be named (the pool would break again on the same trial)."""
        notes = self.notes.read()
        by_key = {s.key: s for s in pending}
        named: set[tuple[str, str]] = set()
        for pid, code in died.exit_codes.items():
            note = notes.get(pid)
            job = by_key.get((note.get("scene"), note.get("method"))) if note else None
            if job is None:
                continue
            how = how_it_died(code)
            self.errors.append({**_entry(job, 0.0, f"{socket.gethostname()}:{pid}"), "worker_died": True,
                                "exit_code": code, "error": f"worker process died ({how}) while running this trial",
                                "traceback": ""})
            log.warning("rope-planning benchmark: a worker process died (%s) running scene %s (%s), method %s, "
                        "seed %d; recorded in %s, the run goes on", how, job.scene_id, job.scene_path,
                        job.spec.method, job.spec.seed, self.out / ERRORS_FILE)
            named.add(job.key)
            self.failed += 1
            self.died += 1
        if not named:
            codes = ", ".join(how_it_died(c) for c in died.exit_codes.values()) or "no exit status"
            raise RopePlanningError(f"a worker process died ({codes}) and the trial it ran cannot be named; "
                                    f"{self.finished} trials finished this session are kept in "
                                    f"{self.out / TRIALS_FILE}; rerun to resume") from None
        return named


def _entry(job: TrialJob, wall_s: float, worker: str) -> dict[str, Any]:
    return {"scene": job.scene_id, "method": job.spec.method, "task": job.task, "seed": job.spec.seed,
            "budget_s": job.spec.budget_s, "wall_s": round(wall_s, 6), "worker": worker, "finished": _now()}
