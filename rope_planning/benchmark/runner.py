"""Run every (scene, method) trial of a suite once, in parallel, resumably.

A run folder holds::

    run.json       what was asked (task, suite id, methods, budget, seed, trial function) + history
    trials.jsonl   one line per finished trial (see `TrialLog`), the only results file
    errors.jsonl   trials whose function raised; they are not finished and rerun on resume
    .lock          held while a run writes, so two runs never share a folder

Resuming is running the same command again: trials already in trials.jsonl are skipped, the rest
run. Methods and scenes may be added on resume; task, suite, budget, seed and trial function may
not change (that would mix incomparable trials in one table).
"""

from __future__ import annotations

import dataclasses
import fcntl
import json
import os
import socket
import time
import traceback
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from rope_planning.benchmark.suites import Suite
from rope_planning.benchmark.trial_functions import TrialFunction
from rope_planning.benchmark.trial_log import TrialLog
from rope_planning.errors import RopePlanningError
from rope_planning.parallel import imap_unordered
from rope_planning.version import __version__

RUN_FORMAT = 1
RUN_MANIFEST = "run.json"
TRIALS_FILE = "trials.jsonl"
ERRORS_FILE = "errors.jsonl"
FIXED_SETTINGS = ("task", "suite_id", "budget_s", "seed", "trial_function")


@dataclasses.dataclass(frozen=True)
class TrialSpec:
    """One trial to run. `scene_json` travels along so a cluster node needs no shared filesystem."""

    task: str
    scene_id: str
    scene_path: str
    scene_json: str
    method: str
    budget_s: float
    seed: int

    @property
    def key(self) -> tuple[str, str]:
        return self.scene_id, self.method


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


def plan_trials(
    suite: Suite, methods: Sequence[str], budget_s: float, seed: int, max_scenes: int | None = None
) -> list[TrialSpec]:
    """All (scene, method) trials, scene-major, so a partial run covers whole scenes first."""
    n = len(suite) if max_scenes is None else min(max_scenes, len(suite))
    specs = []
    for i in range(n):
        path = suite.scene_files[i]
        text = path.read_text()
        for method in methods:
            specs.append(
                TrialSpec(
                    task=suite.task,
                    scene_id=suite.scene_ids[i],
                    scene_path=str(path.resolve()),
                    scene_json=text,
                    method=method,
                    budget_s=float(budget_s),
                    seed=trial_seed(seed, i),
                )
            )
    return specs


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


def execute_trial(job: tuple[TrialFunction, TrialSpec]) -> dict[str, Any]:
    """Worker side: run one trial; never raises, so one bad trial cannot stop the others."""
    fn, spec = job
    scene_path = spec.scene_path
    if not Path(scene_path).exists():  # a cluster node without the suite folder
        import tempfile

        scene_path = os.path.join(tempfile.mkdtemp(prefix="rope_scene_"), f"{spec.scene_id}.json")
        Path(scene_path).write_text(spec.scene_json)
    where = f"{socket.gethostname()}:{os.getpid()}"
    t0 = time.perf_counter()
    try:
        record = _jsonable(fn(spec.task, scene_path, spec.method, spec.budget_s, spec.seed))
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


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


@contextmanager
def _locked(out: Path) -> Iterator[None]:
    with open(out / ".lock", "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RopePlanningError(f"{out} is in use by another benchmark run") from None
        yield


def _write_manifest(out: Path, manifest: dict[str, Any]) -> None:
    tmp = out / (RUN_MANIFEST + ".tmp")
    tmp.write_text(json.dumps(manifest, indent=1) + "\n")
    os.replace(tmp, out / RUN_MANIFEST)


def _merge_manifest(out: Path, asked: dict[str, Any]) -> dict[str, Any]:
    path = out / RUN_MANIFEST
    if not path.exists():
        return {
            "format": RUN_FORMAT,
            **asked,
            "package_version": __version__,
            "created": _now(),
            "sessions": [],
        }
    old = json.loads(path.read_text())
    changed = [k for k in FIXED_SETTINGS if old.get(k) != asked[k]]
    if changed:
        was = ", ".join(f"{k}={old.get(k)!r}" for k in changed)
        raise RopePlanningError(
            f"{out} holds a run with {was}; use the same settings to resume, or a new --out"
        )
    old["methods"] = old["methods"] + [m for m in asked["methods"] if m not in old["methods"]]
    old["n_scenes"] = max(old["n_scenes"], asked["n_scenes"])
    return old


def run_benchmark(
    suite: Suite,
    methods: Sequence[str],
    out: str | Path,
    trial_fn: TrialFunction,
    trial_function_name: str,
    budget_s: float = 180.0,
    seed: int = 0,
    workers: int = 1,
    backend: str = "local",
    address: str | None = None,
    max_scenes: int | None = None,
    progress: bool = True,
    fresh_process: bool = False,
) -> RunSummary:
    """Run the missing trials of (suite x methods) into `out`; see the module docstring.

    `fresh_process`: each trial in a new worker process (see `rope_planning.parallel`).
    """
    if not methods:
        raise RopePlanningError("no methods given")
    if len(set(methods)) != len(methods):
        raise RopePlanningError("a method is listed twice")
    if budget_s < 0:
        raise RopePlanningError(f"budget must be >= 0 s, got {budget_s}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    specs = plan_trials(suite, methods, budget_s, seed, max_scenes)
    asked = {
        "task": suite.task,
        "suite": str(suite.path.resolve()),
        "suite_name": suite.name,
        "suite_id": suite.suite_id,
        "methods": list(methods),
        "n_scenes": len(specs) // len(methods),
        "budget_s": float(budget_s),
        "seed": seed,
        "trial_function": trial_function_name,
    }
    t0 = time.perf_counter()
    with _locked(out):
        manifest = _merge_manifest(out, asked)
        log, errors = TrialLog(out / TRIALS_FILE), TrialLog(out / ERRORS_FILE)
        log.repair()
        done = {(e["scene"], e["method"]) for e in log.read()}
        todo = [s for s in specs if s.key not in done]
        session = {
            "started": _now(),
            "backend": backend,
            "workers": workers,
            "fresh_process": fresh_process,
            "host": socket.gethostname(),
            "to_run": len(todo),
        }
        manifest["sessions"].append(session)
        _write_manifest(out, manifest)
        finished = failed = 0
        bar = tqdm(
            total=len(specs),
            initial=len(specs) - len(todo),
            unit="trial",
            disable=not progress,
            desc=f"{suite.task} benchmark",
            dynamic_ncols=True,
        )
        try:
            for (_, spec), result in imap_unordered(
                execute_trial,
                [(trial_fn, s) for s in todo],
                workers=workers,
                backend=backend,
                address=address,
                fresh_process=fresh_process,
            ):
                entry = {
                    "scene": spec.scene_id,
                    "method": spec.method,
                    "task": spec.task,
                    "seed": spec.seed,
                    "budget_s": spec.budget_s,
                    "wall_s": round(result["wall_s"], 6),
                    "worker": result["worker"],
                    "finished": _now(),
                }
                if result["ok"]:
                    log.append({**entry, "record": result["record"]})
                    finished += 1
                    bar.update(1)
                else:
                    errors.append({**entry, "error": result["error"], "traceback": result["traceback"]})
                    failed += 1
                    bar.set_postfix(errors=failed)
        finally:
            bar.close()
            session.update(finished=_now(), new_trials=finished, errors=failed)
            _write_manifest(out, manifest)
    return RunSummary(
        out=out,
        total=len(specs),
        already_done=len(specs) - len(todo),
        finished=finished,
        errors=failed,
        wall_s=time.perf_counter() - t0,
    )
