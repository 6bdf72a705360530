"""One trial: plan, execute open loop in MuJoCo, measure, recover, replan, until success or budget.

`run_trial(task, scene, TrialSpec(method, budget_s=180, seed=0), models)` -> `TrialRecord` (JSON via `to_dict`).
The budget is read from a trial clock (planning/trial_clock.py, the spec's `config.trial.budget_kind`):
"robot" (default) counts CPU seconds of planning and recovery scoring plus the nominal duration of
every executed action, "wall" wall-clock seconds of planning and simulation; the planners' attempt
limits read the same clock. "extensions" counts the tree extensions of all attempts
(`trial_extensions`): then nothing depends on a clock, the record's planning times are null
(`execution_time` is the nominal robot time), and a seed gives the same record, byte for byte.
Times in a record are seconds of its `budget_clock`.

Record format 2 (`RECORD_FORMAT`) adds what lets a record be checked on its own and the plan-fidelity
figures of `benchmark/plan_fidelity.py`: the goal and its tolerance, the true state after every
attempt (`PlanningAttempt.state_after`), per executed action whether it touched an obstacle
(`obstacle_contacts`) and the count of overstretched actions. Format-1 records (no `record_format`
key) read back with those fields None.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rope_planning.errors import RopePlanningError
from rope_planning.planning.config_parts import TrialConfig
from rope_planning.planning.methods import MethodContext, make_method
from rope_planning.planning.problem_checks import check_problem
from rope_planning.planning.trial_clock import TrialClock, make_clock
from rope_planning.planning.trial_spec import TrialSpec
from rope_planning.scenes.scene import Scene
from rope_planning.sim.rope_env import RopeEnv
from rope_planning.tasks.base import Task
from rope_planning.version import __version__

STOP_REASONS = ("success", "budget", "max_replans", "stuck", "sim_failure", "dropped")  # dropped: grasp failed
RECORD_FORMAT = 2  # 1: no goal, attempt states, contacts or overstretch count


@dataclass
class PlanningAttempt:
    index: int
    started_at: float | None  # s of the budget clock since the trial started (None: extensions budget)
    planning_time: float | None  # s of the budget clock (None: extensions budget)
    status: str  # exact / approximate / not_progressing / no_solution
    tree_size: int
    n_actions: int  # actions in the plan
    predicted_distance: float  # m at the end of the plan, as predicted
    distance_before: float  # m, true, before executing
    distance_after: float  # m, true, after executing the plan (or the recovery action)
    execution_time: float  # s: wall clock, simulation; robot and extensions, nominal robot time
    executed: int  # actions actually executed (fewer when the budget ran out)
    stats: dict[str, Any] = field(default_factory=dict)
    state_after: list[float] | None = None  # [S] true state after executing (m); None: lost rope or format 1


@dataclass
class RecoveryEvent:
    attempt: int  # index of the attempt that was not progressing
    action: list[float]
    predicted_probability: float | None
    distance_after: float  # m


_DISTANCES = ("initial_distance", "final_distance")  # m; null in JSON when the rope was lost


@dataclass
class TrialRecord:
    method: str
    task: str
    scene_file: str | None
    scene_seed: int | None
    scene_kind: str
    seed: int
    budget_s: float
    success: bool
    stop_reason: str
    initial_distance: float  # m
    final_distance: float  # m
    time_spent: float | None  # s of the budget clock: planning + execution + recovery (None: extensions)
    planning_time: float | None  # s: planning and recovery scoring (None: extensions budget)
    execution_time: float  # s: simulation (wall clock), else nominal robot time of the executed actions
    unstable_steps: int = 0  # executed actions the simulator flagged (overstretch, high speed)
    max_grasp_force: float = 0.0  # N, largest grasp force over the executed actions (sim/grasp.py)
    attempts: list[PlanningAttempt] = field(default_factory=list)
    recoveries: list[RecoveryEvent] = field(default_factory=list)
    executed_actions: list[list[float]] = field(default_factory=list)
    config: dict[str, Any] = field(default_factory=dict)
    budget_clock: str = "wall"  # what time_spent/planning_time count: robot, wall, extensions (no clock)
    extensions_used: int = 0  # tree extensions (MPPI: model calls) of all attempts
    version: str = __version__
    goal: list[float] | None = None  # [3] m (None: format 1)
    goal_tolerance: float | None = None  # m, success and "predicted to reach" distance (None: format 1)
    obstacle_contacts: list[bool] | None = None  # per executed action: rope or gripper touched an obstacle
    overstretch_steps: int | None = None  # executed actions stretched beyond the sim's max_stretch
    record_format: int = RECORD_FORMAT

    @property
    def n_attempts(self) -> int:
        return len(self.attempts)

    @property
    def n_recoveries(self) -> int:
        return len(self.recoveries)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["n_attempts"], d["n_recoveries"] = self.n_attempts, self.n_recoveries
        for key in _DISTANCES:  # standard JSON has no Infinity/NaN: a lost rope is null
            if not math.isfinite(d[key]):
                d[key] = None
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrialRecord:
        d = {k: v for k, v in d.items() if k not in ("n_attempts", "n_recoveries")}
        d.setdefault("record_format", 1)
        if not isinstance(d["record_format"], int) or not 1 <= d["record_format"] <= RECORD_FORMAT:
            raise RopePlanningError(f"trial record format {d['record_format']!r} is not one this version reads "
                                    f"(1..{RECORD_FORMAT})")
        d |= {k: float("inf") for k in _DISTANCES if d.get(k) is None}
        d["attempts"] = [PlanningAttempt(**a) for a in d.get("attempts", [])]
        d["recoveries"] = [RecoveryEvent(**r) for r in d.get("recoveries", [])]
        return cls(**d)


@dataclass
class TrialTrace:
    """Arrays for a replay, filled by `run_trial` when given one: search tree edges of every attempt
    ([E, 2, 3] goal-point segments), predicted states of every plan ([K + 1, S]) and all true states."""

    tree_edges: list[np.ndarray] = field(default_factory=list)
    planned_states: list[np.ndarray] = field(default_factory=list)
    executed_states: list[np.ndarray] = field(default_factory=list)


def attempt_limit(config: TrialConfig, remaining: float) -> float:
    """Planning time (s) of the next attempt: `attempt_time_s`, leaving `execution_reserve_s` of the
    `remaining` budget to execute the plan (half of what is left once that is short)."""
    if remaining > 2 * config.execution_reserve_s:
        return min(config.attempt_time_s, remaining - config.execution_reserve_s)
    return min(config.attempt_time_s, 0.5 * remaining)


def run_trial(task: Task, scene: Scene, spec: TrialSpec, models: Any, progress: Callable[[str], None] | None = None,
              trace: TrialTrace | None = None, scene_file: str | None = None,
              clock: TrialClock | None = None) -> TrialRecord:
    """Plan and execute `scene` as `spec` asks (method, budget, seed, planner settings) with `models` (a
    bundle with .dynamics, .classifier, .recovery, .full_dynamics). `clock`: what the budget counts
    (default: a fresh one of `spec.config.trial.budget_kind`, started now; its kind must match). Raises
    RopePlanningError on bad input before any planning."""
    method, budget_s, seed, config = spec.method, spec.budget_s, spec.seed, spec.config
    limits = config.trial
    recipe = make_method(method)
    check_problem(task, scene)
    recipe.check_models(models, task)
    clock = clock or make_clock(limits.budget_kind, _torch_threads())
    if clock.kind != limits.budget_kind:
        raise ValueError(f"a {clock.kind} clock for a config with budget_kind {limits.budget_kind!r}")
    rng = np.random.default_rng(seed)
    ctx = MethodContext(task, scene, models, config, scene.collision_world(), rng)
    planner, recovery = recipe.build(ctx)
    env = RopeEnv(task, scene)
    state, _ = env.reset(seed=seed)
    say = progress or (lambda line: None)
    if progress is not None and hasattr(planner, "heartbeat"):
        planner.heartbeat = progress  # a long attempt prints a status line every few seconds
    timed = clock.timed
    record = TrialRecord(method=method, task=task.name, scene_file=scene_file, scene_seed=scene.seed,
                         scene_kind=scene.kind, seed=seed, budget_s=budget_s, success=False, stop_reason="budget",
                         initial_distance=float(task.goal_distance(state, scene.goal)), final_distance=float("nan"),
                         time_spent=0.0, planning_time=0.0 if timed else None, execution_time=0.0,
                         config=config.to_dict(), budget_clock=clock.kind,
                         goal=[float(v) for v in scene.goal], goal_tolerance=float(task.goal_tolerance),
                         obstacle_contacts=[], overstretch_steps=0)
    if trace is not None:
        trace.executed_states.append(state.copy())
    distance = record.initial_distance
    stuck = 0
    dropped = False  # a gripper lost the rope: the trial ends as a failure

    def execute(actions: np.ndarray) -> tuple[int, float, bool]:
        """Execute while budget remains -> (executed count, seconds they cost on the clock, state still finite)."""
        nonlocal state, dropped
        spent, n = 0.0, 0
        for a in actions:
            if timed and clock.now() >= budget_s:
                break
            a = np.asarray(a, dtype=float)
            (state, _, _, _, info), cost = clock.execute(lambda a=a: env.step(a), task.action_robot_seconds(state, a))
            spent += cost
            record.executed_actions.append([float(v) for v in a])
            if trace is not None:
                trace.executed_states.append(state.copy())
            n += 1
            record.unstable_steps += not info["stable"]
            record.overstretch_steps += info["stretch"] > task.sim.max_stretch
            record.obstacle_contacts.append(bool(info["obstacle_contact"] or info["gripper_depth"] > 0.0))
            record.max_grasp_force = max(record.max_grasp_force, float(np.max(info["grasp_force"], initial=0.0)))
            if info["dropped"]:
                dropped = True
                break
            if not np.isfinite(state).all():
                return n, spent, False
        return n, spent, True

    while distance > task.goal_tolerance:
        remaining = budget_s - clock.now() if timed else limits.trial_extensions - record.extensions_used
        if remaining <= 0:
            record.stop_reason = "budget"
            break
        if len(record.attempts) >= limits.max_replans:
            record.stop_reason = "max_replans"
            break
        started = clock.now()
        attempt_seed = seed + len(record.attempts)
        if timed:
            result = planner.plan(state, attempt_limit(limits, remaining), seed=attempt_seed, clock=clock.now)
        else:
            result = planner.plan(state, math.inf, seed=attempt_seed,
                                  max_extensions=int(min(limits.attempt_extensions, remaining)))
        record.extensions_used += int(result.stats.get("extensions", 0))
        planning_time = result.planning_time
        if trace is not None:
            trace.tree_edges.append(result.tree_edges if result.tree_edges is not None else np.zeros((0, 2, 3)))
            trace.planned_states.append(result.planned_states)
        before = distance
        executed, spent, finite = 0, 0.0, True
        if result.status == "not_progressing":
            stuck += 1
            if recovery is not None:
                ts = clock.now()
                action, p = recovery.choose(state, rng)
                planning_time += clock.now() - ts  # recovery scoring counts as planning
                executed, spent, finite = execute(action[None])
                record.recoveries.append(RecoveryEvent(len(record.attempts), [float(v) for v in action], p,
                                                       float(task.goal_distance(state, scene.goal))))
        else:
            stuck = 0
            executed, spent, finite = execute(result.actions)
        record.execution_time += spent
        if timed:
            record.planning_time += planning_time
        distance = float(task.goal_distance(state, scene.goal))
        attempt = PlanningAttempt(len(record.attempts), started if timed else None, planning_time if timed else None,
                                  result.status, result.tree_size, len(result.actions), result.predicted_distance,
                                  before, distance, spent, executed, dict(result.stats),
                                  [float(v) for v in state] if np.isfinite(state).all() else None)
        record.attempts.append(attempt)
        say(f"attempt {attempt.index + 1}: {result.status}, "
            + (f"{planning_time:.1f} s, " if timed else "")
            + f"tree {result.tree_size}, {executed} actions -> distance {distance:.3f} m, "
            f"recoveries {record.n_recoveries}, "
            + (f"{clock.now():.0f}/{budget_s:.0f} s ({clock.kind})" if timed
               else f"{record.extensions_used}/{limits.trial_extensions} extensions"))
        if dropped:
            record.stop_reason = "dropped"
            break
        if not finite:
            record.stop_reason = "sim_failure"
            break
        if recovery is None and stuck >= limits.max_stuck_replans:
            record.stop_reason = "stuck"
            break
    else:
        record.stop_reason = "success"
    record.success = distance <= task.goal_tolerance and not dropped
    record.final_distance = distance
    record.time_spent = clock.now() if timed else None
    return record


def _torch_threads() -> int:
    """CPU threads torch computes with in this process (1 when torch is not loaded)."""
    torch = sys.modules.get("torch")
    return int(torch.get_num_threads()) if torch is not None else 1
