"""Trial functions: what the benchmark runs for one (scene, method) pair.

A trial function is any picklable callable
``fn(task_name, scene_path, method, budget_s, seed) -> dict`` that returns a JSON-serialisable
trial record with at least ``final_distance`` (m), ``time_s`` (s), ``attempts`` (list) and
``recoveries`` (int). Its result must depend only on its arguments, so that a run gives the same
records on any worker or backend.

- `PlannerTrial`: the real one; imports the planner (and the models) lazily, in the worker.
- `synthetic_trial`: no planning; spends `budget_s` seconds asleep and returns a pseudo-random
  record drawn from (scene, method, seed). For testing the machinery and seeing its parallelism.
- `noop_trial`: returns at once; measures the benchmark's own overhead.
"""

from __future__ import annotations

import dataclasses
import importlib
import time
import zlib
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from rope_planning.errors import RopePlanningError

TrialFunction = Callable[[str, str, str, float, int], dict[str, Any]]
BUILTIN_TRIALS = ("planner", "synthetic", "noop")


@lru_cache(maxsize=4)
def _models(task_name: str, models_dir: str | None) -> Any:
    from rope_planning.models import default_models_dir, load_model_bundle

    return load_model_bundle(models_dir or default_models_dir(task_name), task_name)


@dataclasses.dataclass(frozen=True)
class PlannerTrial:
    """Plan and execute one scene with `rope_planning.planning.run_trial`.

    `models_dir`: trained model runs to use instead of the task's defaults shipped in data/.
    Models are loaded once per worker process and reused for its later trials.
    """

    models_dir: str | None = None

    def __call__(
        self, task_name: str, scene_path: str, method: str, budget_s: float, seed: int
    ) -> dict[str, Any]:
        import torch

        from rope_planning.planning import run_trial
        from rope_planning.scenes import Scene

        torch.set_num_threads(1)
        scene = Scene.load(scene_path)
        record = run_trial(
            scene.make_task(),
            scene,
            method,
            _models(task_name, self.models_dir),
            budget_s=budget_s,
            seed=seed,
        )
        if hasattr(record, "to_dict"):
            return record.to_dict()
        return dataclasses.asdict(record) if dataclasses.is_dataclass(record) else dict(record)


def _unit(*parts: object) -> float:
    """A stable pseudo-random number in [0, 1) from the parts (same on every machine)."""
    return zlib.crc32("/".join(map(str, parts)).encode()) / 2**32


def synthetic_trial(
    task_name: str, scene_path: str, method: str, budget_s: float, seed: int
) -> dict[str, Any]:
    """A fake trial lasting `budget_s` seconds with a deterministic, method-dependent outcome."""
    scene = Path(scene_path).stem
    time.sleep(budget_s)
    rng = np.random.default_rng([zlib.crc32(f"{task_name}/{scene}/{method}".encode()), seed])
    skill = 0.3 + 0.6 * _unit(task_name, method)  # per-method success tendency
    reached = rng.random() < skill
    final = float(rng.uniform(0.0, 0.05) if reached else 0.05 + rng.exponential(0.08))
    n_attempts = int(rng.integers(1, 5))
    attempts = [
        {
            "time": round(budget_s / n_attempts, 6),
            "status": "exact" if reached else "approximate",
            "tree_size": int(rng.integers(10, 2000)),
        }
        for _ in range(n_attempts)
    ]
    return {
        "method": method,
        "task": task_name,
        "scene": scene,
        "seed": seed,
        "attempts": attempts,
        "executed_actions": [],
        "recoveries": int(rng.integers(0, 3)),
        "final_distance": final,
        "success": final <= 0.05,
        "time_s": float(budget_s),
    }


def noop_trial(task_name: str, scene_path: str, method: str, budget_s: float, seed: int) -> dict[str, Any]:
    """Does nothing: what is left of a run's time is the benchmark's own cost."""
    return {
        "method": method,
        "task": task_name,
        "scene": Path(scene_path).stem,
        "seed": seed,
        "attempts": [],
        "executed_actions": [],
        "recoveries": 0,
        "final_distance": 0.0,
        "success": True,
        "time_s": 0.0,
    }


def resolve_trial_function(spec: str, models_dir: str | None = None) -> TrialFunction:
    """`spec`: 'planner', 'synthetic', 'noop', or 'package.module:function' (any importable callable)."""
    if spec == "planner":
        return PlannerTrial(models_dir)
    if spec == "synthetic":
        return synthetic_trial
    if spec == "noop":
        return noop_trial
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise RopePlanningError(
            f"unknown trial function {spec!r} (expected one of "
            f"{', '.join(BUILTIN_TRIALS)} or MODULE:FUNCTION)"
        )
    try:
        fn = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as e:
        raise RopePlanningError(f"cannot load trial function {spec!r}: {e}") from None
    if not callable(fn):
        raise RopePlanningError(f"trial function {spec!r} is not callable")
    return fn
