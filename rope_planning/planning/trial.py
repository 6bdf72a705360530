"""One trial: plan, execute open loop in MuJoCo, measure, recover, replan, until success or budget.

`run_trial(task, scene, TrialSpec(method, budget_s=180, seed=0), models)` -> `TrialRecord` (JSON via `to_dict`).
The budget is read from a trial clock (planning/trial_clock.py, the spec's `config.trial.budget_kind`):
"robot" (default) counts CPU seconds of planning and recovery scoring plus the nominal duration of
every executed action, "wall" wall-clock seconds of planning and simulation; the planners' attempt
limits read the same clock. "extensions" counts the tree extensions of all attempts
(`trial_extensions`): then nothing depends on a clock, the record's planning times are null
(`execution_time` is the nominal robot time), and a seed gives the same record, byte for byte.
Times in a record are seconds of its `budget_clock`. The record and its format: planning/trial_record.py;
the budget: planning/trial_budget.py; the loop itself: planning/trial_execution.py.

Record format 2 (`RECORD_FORMAT`) adds what lets a record be checked on its own and the plan-fidelity
figures of `benchmark/plan_fidelity.py`: the goal and its tolerance, the true state after every
attempt (`PlanningAttempt.state_after`), per executed action whether it touched an obstacle
(`obstacle_contacts`) and the count of overstretched actions. Format-1 records (no `record_format`
key) read back with those fields None.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from rope_planning.models.interfaces import ModelSet
from rope_planning.planning.methods import MethodContext, make_method
from rope_planning.planning.problem_checks import check_problem
from rope_planning.planning.trial_budget import attempt_limit, make_budget
from rope_planning.planning.trial_clock import TrialClock, make_clock
from rope_planning.planning.trial_execution import ActionRunner, TrialLoop
from rope_planning.planning.trial_record import (RECORD_FORMAT, STOP_REASONS, PlanningAttempt, RecoveryEvent,
                                                 TrialRecord, TrialTrace)
from rope_planning.planning.trial_spec import TrialSpec
from rope_planning.scenes.scene import Scene
from rope_planning.sim.rope_env import RopeEnv
from rope_planning.tasks.base import Task

__all__ = ["RECORD_FORMAT", "STOP_REASONS", "PlanningAttempt", "RecoveryEvent", "TrialRecord", "TrialTrace",
           "TrialOptions", "attempt_limit", "run_trial"]


@dataclasses.dataclass(frozen=True)
class TrialOptions:
    """How `run_trial` runs and reports, beyond what the spec asks: `progress` gets status lines, `trace`
    collects the executed states and plans (for a replay), `scene_file` is recorded with the trial, `clock`
    is what the budget counts (default: a fresh one of `spec.config.trial.budget_kind`, started now; its
    kind must match), `checked`: the caller (a command that checks a scene before loading its models) has
    run `check_problem` and `Method.check_models` already, so each runs once."""

    progress: Callable[[str], None] | None = None
    trace: TrialTrace | None = None
    scene_file: str | None = None
    clock: TrialClock | None = None
    checked: bool = False


def run_trial(task: Task, scene: Scene, spec: TrialSpec, models: ModelSet, options: TrialOptions | None = None,
              **keywords: Any) -> TrialRecord:
    """Plan and execute `scene` as `spec` asks (method, budget, seed, planner settings) with `models` (the
    learned `ModelBundle` or any `ModelSet`), run as `options` say; `keywords`: the fields of a
    `TrialOptions` instead (``run_trial(..., progress=print, clock=c)``). Raises RopePlanningError on bad
    input before any planning (`check_problem`, `Method.check_models`) unless `options.checked`."""
    if options is not None and keywords:
        raise TypeError("run_trial takes options or TrialOptions keywords, not both")
    options = options or TrialOptions(**keywords)
    progress, clock = options.progress, options.clock
    limits = spec.config.trial
    recipe = make_method(spec.method)
    if not options.checked:
        check_problem(task, scene)
        recipe.check_models(models, task)
    clock = clock or make_clock(limits.budget_kind, _torch_threads())
    if clock.kind != limits.budget_kind:
        raise ValueError(f"a {clock.kind} clock for a config with budget_kind {limits.budget_kind!r}")
    rng = np.random.default_rng(spec.seed)
    ctx = MethodContext(task, scene, models, spec.config, scene.collision_world(), rng)
    planner, recovery = recipe.build(ctx, checked=True)
    env = RopeEnv(task, scene)
    state, _ = env.reset(seed=spec.seed)
    if progress is not None and hasattr(planner, "heartbeat"):
        planner.heartbeat = progress  # a long attempt prints a status line every few seconds
    record = _new_record(task, scene, spec, state, clock.kind, options.scene_file)
    if options.trace is not None:
        options.trace.executed_states.append(state.copy())
    runner = ActionRunner(task, env, state, make_budget(clock, spec.budget_s, limits), record, options.trace)
    loop = TrialLoop(scene=scene, seed=spec.seed, limits=limits, planner=planner, recovery=recovery, rng=rng,
                     runner=runner, say=progress or (lambda line: None))
    return loop.run()


def _new_record(task: Task, scene: Scene, spec: TrialSpec, state: np.ndarray, clock_kind: str,
                scene_file: str | None) -> TrialRecord:
    """The record of a trial about to start from `state` [S] (its outcome and times are set by `TrialLoop.run`)."""
    return TrialRecord(method=spec.method, task=task.name, scene_file=scene_file, scene_seed=scene.seed,
                       scene_kind=scene.kind, seed=spec.seed, budget_s=spec.budget_s, success=False,
                       stop_reason="budget", initial_distance=float(task.goal_distance(state, scene.goal)),
                       final_distance=float("nan"), time_spent=None, planning_time=None, execution_time=0.0,
                       config=spec.config.to_dict(), budget_clock=clock_kind,
                       goal=[float(v) for v in scene.goal], goal_tolerance=float(task.goal_tolerance),
                       obstacle_contacts=[], overstretch_steps=0)


def _torch_threads() -> int:
    """CPU threads torch computes with in this process (1 when torch is not loaded)."""
    torch = sys.modules.get("torch")
    return int(torch.get_num_threads()) if torch is not None else 1
