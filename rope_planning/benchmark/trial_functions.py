"""Trial functions: what the benchmark runs for one (scene, method) pair, under one contract.

A trial function is a picklable `TrialFunction`: `run_spec(task_name, scene_path, spec) -> dict` runs
one `TrialSpec` and returns a JSON-serialisable trial record with at least ``final_distance`` (m),
``time_spent`` (s), ``attempts`` and ``recoveries`` (lists, or counts), as
`rope_planning.planning.TrialRecord.to_dict()` gives; `planner_config()` is the config of the specs the
benchmark makes, `budget_clock` what their budget counts, `describe(task_name)` what the trials depend
on beyond their arguments (kept fixed by the run header), `check_methods(methods)` refuses unknown
methods before any trial. Its result must depend only on its arguments, so that a run gives the same
records on any worker or backend. `TrialFunctionBase` holds the defaults; a plain function
``fn(task_name, scene_path, method, budget_s, seed) -> dict`` becomes one through `FunctionTrial`
(`as_trial_function`). `resolve_trial_function` looks a name up in `TRIAL_FUNCTIONS`, or imports
'package.module:function'.

- `PlannerTrial` ('planner'): the real one; imports the planner (and the models) lazily, in the worker,
  and runs every trial with its resolved `PlannerConfig` (which also names the budget clock).
- `synthetic_trial` ('synthetic'): no planning; spends `budget_s` seconds asleep and returns a
  pseudo-random record drawn from (scene, method, seed). For testing the machinery and its parallelism.
- `noop_trial` ('noop'): returns at once; measures the benchmark's own overhead.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import time
import zlib
from collections.abc import Callable, Sequence
from functools import lru_cache, partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from rope_planning.errors import RopePlanningError
from rope_planning.tasks import task_class

if TYPE_CHECKING:  # imported where used: this module loads without the planner
    from rope_planning.models.bundle import ModelBundle
    from rope_planning.planning.config import PlannerConfig
    from rope_planning.planning.trial_spec import TrialSpec

PlainTrialFunction = Callable[[str, str, str, float, int], dict[str, Any]]  # (task, scene_path, method, budget_s, seed)


@runtime_checkable
class TrialFunction(Protocol):
    """The one contract between the benchmark and what it runs per trial (see the module docstring)."""

    @property
    def budget_clock(self) -> str:
        """What the budget of its trials counts: robot, wall or extensions."""
        ...

    def planner_config(self) -> PlannerConfig: ...

    def run_spec(self, task_name: str, scene_path: str, spec: TrialSpec) -> dict[str, Any]: ...

    def describe(self, task_name: str) -> dict[str, Any]: ...

    def check_methods(self, methods: Sequence[str]) -> None: ...


class TrialFunctionBase:
    """The defaults of `TrialFunction`: a wall budget, the default planner config on that clock, nothing to
    describe, every method accepted, and `run_spec` calling ``self(task_name, scene_path, method, budget_s,
    seed)``. A subclass defines `__call__` or `run_spec` and overrides what else it needs."""

    budget_clock: str = "wall"

    def planner_config(self) -> PlannerConfig:
        """The defaults with this function's budget clock (such functions read only method, budget and seed)."""
        from rope_planning.planning.config import PlannerConfig

        return PlannerConfig(budget_kind=self.budget_clock)

    def run_spec(self, task_name: str, scene_path: str, spec: TrialSpec) -> dict[str, Any]:
        call: PlainTrialFunction = self  # type: ignore[assignment]  # a subclass without run_spec has __call__
        return call(task_name, scene_path, spec.method, spec.budget_s, spec.seed)

    def describe(self, task_name: str) -> dict[str, Any]:
        return {}

    def check_methods(self, methods: Sequence[str]) -> None:
        return None


@dataclasses.dataclass(frozen=True)
class FunctionTrial(TrialFunctionBase):
    """A plain function ``fn(task_name, scene_path, method, budget_s, seed)`` as a `TrialFunction`."""

    fn: PlainTrialFunction
    budget_clock: str = "wall"

    def __call__(self, task_name: str, scene_path: str, method: str, budget_s: float, seed: int) -> dict[str, Any]:
        return self.fn(task_name, scene_path, method, budget_s, seed)


def as_trial_function(fn: TrialFunction | PlainTrialFunction) -> TrialFunction:
    """`fn` itself when it keeps the `TrialFunction` contract, a `FunctionTrial` when it is a plain function;
    any other object is refused (subclass `TrialFunctionBase` to keep the contract)."""
    if isinstance(fn, TrialFunction):
        return fn
    if inspect.isroutine(fn) or isinstance(fn, partial):
        return FunctionTrial(fn)
    raise RopePlanningError(f"trial function {fn!r} is neither a function fn(task, scene_path, method, budget_s, "
                            f"seed) nor a TrialFunction (subclass benchmark.trial_functions.TrialFunctionBase)")


@lru_cache(maxsize=4)
def _models(task_name: str, models_dir: str | None) -> ModelBundle:
    from rope_planning.models import default_models_dir, load_model_bundle

    return load_model_bundle(models_dir or default_models_dir(task_name), task_name)


@dataclasses.dataclass(frozen=True)
class PlannerTrial(TrialFunctionBase):
    """Plan and execute one scene with `rope_planning.planning.run_trial`.

    `models_dir`: trained model runs to use instead of the task's defaults shipped in data/.
    `config`: the resolved planner settings every trial runs with (None: the defaults); its
    `budget_kind` is the run's budget clock. Models are loaded once per worker process and reused
    for its later trials.
    """

    models_dir: str | None = None
    config: PlannerConfig | None = None
    device: str = "cpu"  # torch device of the models (models/devices.py); not in the run header

    def planner_config(self) -> PlannerConfig:
        from rope_planning.planning.config import PlannerConfig

        return self.config if self.config is not None else PlannerConfig()

    @property  # type: ignore[override]  # read from the config
    def budget_clock(self) -> str:
        return str(self.planner_config().trial.budget_kind)

    def __call__(self, task_name: str, scene_path: str, method: str, budget_s: float, seed: int) -> dict[str, Any]:
        from rope_planning.planning.trial_spec import TrialSpec

        return self.run_spec(task_name, scene_path, TrialSpec(method, budget_s, seed, self.planner_config()))

    def run_spec(self, task_name: str, scene_path: str, spec: TrialSpec) -> dict[str, Any]:
        """Run `spec` on the scene file -> its `TrialRecord` dict."""
        import torch

        from rope_planning import planning
        from rope_planning.scenes import Scene

        torch.set_num_threads(1)
        scene = Scene.load(scene_path)
        models = _models(task_name, self.models_dir)
        if self.device != "cpu":
            models.to(self.device)  # the worker's cached bundle, moved once (a no-op afterwards)
        return planning.run_trial(scene.make_task(), scene, spec, models, scene_file=scene_path).to_dict()

    def describe(self, task_name: str) -> dict[str, Any]:
        """What the trials depend on beyond their arguments (the run header keeps it fixed): the full
        planner config and the SHA-256 of every model checkpoint."""
        from rope_planning.models import default_models_dir
        from rope_planning.models.bundle import bundle_checksums

        models = Path(self.models_dir or default_models_dir(task_name))
        if not models.is_dir():
            raise RopePlanningError(f"models directory not found: {models}")
        return {"planner_config": self.planner_config().to_dict(), "models": bundle_checksums(models)}

    def check_methods(self, methods: Sequence[str]) -> None:
        """Refuse unknown method names before any trial starts."""
        from rope_planning.planning import method_names

        unknown = [m for m in methods if m not in method_names()]
        if unknown:
            raise RopePlanningError(f"unknown method(s) {', '.join(unknown)} (known: {', '.join(method_names())})")


def _unit(*parts: object) -> float:
    """A stable pseudo-random number in [0, 1) from the parts (same on every machine)."""
    return zlib.crc32("/".join(map(str, parts)).encode()) / 2**32


@dataclasses.dataclass(frozen=True)
class _TrialArgs:
    """The arguments of a plain trial function: which trial a record is of."""

    task_name: str
    scene_path: str
    method: str
    budget_s: float
    seed: int


def _record(trial: _TrialArgs, final: float, time_spent: float, attempts: list[dict[str, Any]],
            n_recoveries: int) -> dict[str, Any]:
    """A dict with the keys of `rope_planning.planning.TrialRecord.to_dict()` that the report reads."""
    return {"method": trial.method, "task": trial.task_name, "scene_file": trial.scene_path, "seed": trial.seed,
            "budget_s": trial.budget_s, "success": final <= task_class(trial.task_name).goal_tolerance,
            "final_distance": final, "time_spent": time_spent, "attempts": attempts,
            "recoveries": [{"attempt": i} for i in range(n_recoveries)], "executed_actions": [],
            "n_attempts": len(attempts), "n_recoveries": n_recoveries}


def synthetic_trial(task_name: str, scene_path: str, method: str, budget_s: float, seed: int) -> dict[str, Any]:
    """A fake trial lasting `budget_s` seconds with a deterministic, method-dependent outcome."""
    scene = Path(scene_path).stem
    time.sleep(budget_s)
    rng = np.random.default_rng([zlib.crc32(f"{task_name}/{scene}/{method}".encode()), seed])
    skill = 0.3 + 0.6 * _unit(task_name, method)  # per-method success tendency
    reached = rng.random() < skill
    final = float(rng.uniform(0.0, 0.05) if reached else 0.05 + rng.exponential(0.08))
    n = int(rng.integers(1, 5))
    attempts = [{"index": i, "planning_time": budget_s / n, "status": "exact" if reached else "approximate",
                 "tree_size": int(rng.integers(10, 2000))} for i in range(n)]
    return _record(_TrialArgs(task_name, scene_path, method, budget_s, seed), final, float(budget_s), attempts,
                   int(rng.integers(0, 3)))


def noop_trial(task_name: str, scene_path: str, method: str, budget_s: float, seed: int) -> dict[str, Any]:
    """Does nothing: what is left of a run's time is the benchmark's own cost."""
    return _record(_TrialArgs(task_name, scene_path, method, budget_s, seed), 0.0, 0.0, [], 0)


TRIAL_FUNCTIONS: dict[str, Callable[[str | None, PlannerConfig | None, str], TrialFunction]] = {
    "planner": PlannerTrial,
    "synthetic": lambda models_dir, config, device: FunctionTrial(synthetic_trial),
    "noop": lambda models_dir, config, device: FunctionTrial(noop_trial),
}
BUILTIN_TRIALS = tuple(TRIAL_FUNCTIONS)


def resolve_trial_function(spec: str, models_dir: str | None = None, config: PlannerConfig | None = None,
                           device: str = "cpu") -> TrialFunction:
    """`spec`: a name of `TRIAL_FUNCTIONS` ('planner', 'synthetic', 'noop') or 'package.module:function' (an
    importable plain function or `TrialFunction`). `config` / `device`: the planner's resolved PlannerConfig
    and the models' torch device ('planner' only)."""
    make = TRIAL_FUNCTIONS.get(spec)
    return make(models_dir, config, device) if make is not None else _import_trial_function(spec)


def _import_trial_function(spec: str) -> TrialFunction:
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise RopePlanningError(
            f"unknown trial function {spec!r} (expected one of {', '.join(BUILTIN_TRIALS)} or MODULE:FUNCTION)"
        )
    try:
        fn = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as e:
        raise RopePlanningError(f"cannot load trial function {spec!r}: {e}") from None
    if not callable(fn) and not isinstance(fn, TrialFunction):
        raise RopePlanningError(f"trial function {spec!r} is not callable")
    return as_trial_function(fn)
