"""The plan-execute-recover loop of one trial (`TrialLoop.run`), built by `run_trial` (planning/trial.py).

`ActionRunner` executes actions open loop in MuJoCo while the budget allows, keeps the true state and
writes what each action did into the record (and the trace). `TrialLoop` plans from the true state,
executes the plan (or a recovery action when the attempt is not progressing), records the attempt and
decides when the trial stops (`STOP_REASONS`). All budget questions go to a `TrialBudget`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rope_planning.planning.config_parts import TrialConfig
from rope_planning.planning.methods import Planner
from rope_planning.planning.plan_result import PlanResult
from rope_planning.planning.recovery_policy import RecoveryPolicy
from rope_planning.planning.trial_budget import TrialBudget
from rope_planning.planning.trial_record import PlanningAttempt, RecoveryEvent, TrialRecord, TrialTrace
from rope_planning.scenes.scene import Scene
from rope_planning.sim.rope_env import RopeEnv
from rope_planning.tasks.base import Task


@dataclass(frozen=True)
class Executed:
    """What executing a plan (or a recovery action) did."""

    actions: int = 0  # actions actually executed (fewer when the budget ran out or the rope was lost)
    seconds: float = 0.0  # what they cost on the budget clock
    finite: bool = True  # False: the simulation's state is no longer finite


class ActionRunner:
    """Steps `env` from `state` [S]; every executed action goes into `record` (and `trace`)."""

    def __init__(self, task: Task, env: RopeEnv, state: np.ndarray, budget: TrialBudget, record: TrialRecord,
                 trace: TrialTrace | None):
        self.task, self.env, self.state, self.budget, self.record, self.trace = task, env, state, budget, record, trace
        self.dropped = False  # a gripper lost the rope: the trial ends as a failure

    def execute(self, actions: np.ndarray) -> Executed:
        """Execute `actions` [K, A] while the budget allows; stops at a drop or a non-finite state."""
        clock, spent, n = self.budget.clock, 0.0, 0
        for a in actions:
            if not self.budget.may_execute():
                break
            a = np.asarray(a, dtype=float)
            (self.state, _, _, _, info), cost = clock.execute(lambda a=a: self.env.step(a),
                                                              self.task.action_robot_seconds(self.state, a))
            spent += cost
            n += 1
            self._note(a, info)
            if info["dropped"]:
                self.dropped = True
                break
            if not np.isfinite(self.state).all():
                return Executed(n, spent, False)
        return Executed(n, spent, True)

    def _note(self, action: np.ndarray, info: dict) -> None:
        record = self.record
        record.executed_actions.append([float(v) for v in action])
        if self.trace is not None:
            self.trace.executed_states.append(self.state.copy())
        record.unstable_steps += not info["stable"]
        record.overstretch_steps += info["stretch"] > self.task.sim.max_stretch
        record.obstacle_contacts.append(bool(info["obstacle_contact"] or info["gripper_depth"] > 0.0))
        record.max_grasp_force = max(record.max_grasp_force, float(np.max(info["grasp_force"], initial=0.0)))

    def distance(self, scene: Scene) -> float:
        """m, true distance of the rope from the scene's goal."""
        return float(self.task.goal_distance(self.state, scene.goal))


@dataclass
class TrialLoop:
    """Plan, execute, recover, replan from `runner`'s true state until the trial stops."""

    scene: Scene
    seed: int  # attempt i plans with seed + i
    limits: TrialConfig
    planner: Planner
    recovery: RecoveryPolicy | None
    rng: np.random.Generator
    runner: ActionRunner
    say: Callable[[str], None]
    stuck: int = 0  # not-progressing attempts in a row

    def run(self) -> TrialRecord:
        """Attempts until the goal is reached or a limit stops the trial -> the finished record."""
        record, budget, task = self.runner.record, self.runner.budget, self.runner.task
        distance = record.initial_distance
        stop = None
        while stop is None:
            stop, distance = self._step(distance)
        record.stop_reason = stop
        record.success = distance <= task.goal_tolerance and not self.runner.dropped
        record.final_distance = distance
        record.extensions_used = budget.extensions_used
        record.planning_time = budget.planning_time()
        record.time_spent = budget.time_spent()
        return record

    def _step(self, distance: float) -> tuple[str | None, float]:
        """One attempt from `distance` (m) -> (why the trial stops, None to go on; distance after)."""
        if distance <= self.runner.task.goal_tolerance:
            return "success", distance
        remaining = self.runner.budget.remaining()
        if remaining <= 0:
            return "budget", distance
        if len(self.runner.record.attempts) >= self.limits.max_replans:
            return "max_replans", distance
        executed, distance = self._attempt(remaining, distance)
        if self.runner.dropped:
            return "dropped", distance
        if not executed.finite:
            return "sim_failure", distance
        if self.recovery is None and self.stuck >= self.limits.max_stuck_replans:
            return "stuck", distance
        return None, distance

    def _attempt(self, remaining: float, before: float) -> tuple[Executed, float]:
        """Plan with `remaining` budget, execute the plan or a recovery action, record the attempt
        -> (what was executed, true distance after, m)."""
        runner, budget, record = self.runner, self.runner.budget, self.runner.record
        started = budget.clock.now()
        result = budget.plan(self.planner, runner.state, self.seed + len(record.attempts), remaining)
        if runner.trace is not None:
            edges = result.tree_edges if result.tree_edges is not None else np.zeros((0, 2, 3))
            runner.trace.tree_edges.append(edges)
            runner.trace.planned_states.append(result.planned_states)
        executed, scoring_s = self._execute(result)
        planning_s = result.planning_time + scoring_s  # recovery scoring counts as planning
        record.execution_time += executed.seconds
        budget.count_planning(planning_s)
        distance = runner.distance(self.scene)
        attempt = PlanningAttempt(
            index=len(record.attempts), started_at=budget.seconds(started), planning_time=budget.seconds(planning_s),
            status=result.status, tree_size=result.tree_size, n_actions=len(result.actions),
            predicted_distance=result.predicted_distance, distance_before=before, distance_after=distance,
            execution_time=executed.seconds, executed=executed.actions, stats=dict(result.stats),
            state_after=[float(v) for v in runner.state] if np.isfinite(runner.state).all() else None)
        record.attempts.append(attempt)
        self.say(f"attempt {attempt.index + 1}: {result.status}, " + budget.planning_note(planning_s)
                 + f"tree {result.tree_size}, {executed.actions} actions -> distance {distance:.3f} m, "
                 f"recoveries {record.n_recoveries}, " + budget.progress_note())
        return executed, distance

    def _execute(self, result: PlanResult) -> tuple[Executed, float]:
        """Execute the plan, or a recovery action when the attempt is not progressing (nothing without a
        recovery policy) -> (what was executed, seconds of recovery scoring)."""
        if result.status != "not_progressing":
            self.stuck = 0
            return self.runner.execute(result.actions), 0.0
        self.stuck += 1
        if self.recovery is None:
            return Executed(), 0.0
        runner = self.runner
        (action, p), scoring_s = runner.budget.measure(lambda: self.recovery.choose(runner.state, self.rng))
        executed = runner.execute(action[None])
        runner.record.recoveries.append(RecoveryEvent(attempt=len(runner.record.attempts),
                                                      action=[float(v) for v in action], predicted_probability=p,
                                                      distance_after=runner.distance(self.scene)))
        return executed, scoring_s
