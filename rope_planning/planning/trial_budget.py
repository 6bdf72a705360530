"""A trial's budget on its clock: what remains, the next attempt's limit, what a record holds.

`make_budget(clock, budget_s, limits)` -> a `SecondsBudget` for a timed clock (robot, wall: seconds of
`budget_s`, each attempt limited by `attempt_limit`) or an `ExtensionsBudget` for the extensions
clock (tree extensions: `limits.attempt_extensions` per attempt, `limits.trial_extensions` per trial;
planning is not timed, so the record's planning times are None). `run_trial` (planning/trial.py)
reads only this object, whatever the budget counts.

Every progress line it writes names its clock and shows used/budget in the budget's own unit, with the
wall seconds since the trial started beside it: ``4.2/10 robot s (wall 9 s)``,
``3,100/20,000 extensions (wall 9 s)``. A planner's heartbeat (`OmplPlanner.heartbeat`: what the
running attempt has done, e.g. "3,100 extensions, 20 rejected by the gate") is prefixed so while
`plan` runs: ``planning: 4.2/10 robot s (wall 9 s), 3,100 extensions, 20 rejected by the gate``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TypeVar

import numpy as np

from rope_planning.planning.config_parts import TrialConfig
from rope_planning.planning.methods import Planner
from rope_planning.planning.plan_result import PlanResult
from rope_planning.planning.trial_clock import TrialClock

T = TypeVar("T")


def attempt_limit(config: TrialConfig, remaining: float) -> float:
    """Planning time (s) of the next attempt: `attempt_time_s`, leaving `execution_reserve_s` of the
    `remaining` budget to execute the plan (half of what is left once that is short)."""
    if remaining > 2 * config.execution_reserve_s:
        return min(config.attempt_time_s, remaining - config.execution_reserve_s)
    return min(config.attempt_time_s, 0.5 * remaining)


class TrialBudget:
    """What both budgets share: the clock, the limits, the tree extensions and planning seconds spent."""

    def __init__(self, clock: TrialClock, budget_s: float, limits: TrialConfig,
                 wall: Callable[[], float] = time.monotonic):
        self.clock, self.budget_s, self.limits = clock, budget_s, limits
        self.wall, self.wall0 = wall, wall()  # wall seconds, for the progress lines only
        self.extensions_used = 0  # tree extensions (MPPI: model calls) of all attempts
        self.planning_s = 0.0  # s of the clock: planning and recovery scoring (counted on a timed clock only)

    def remaining(self) -> float:
        """What is left of the budget, in its own unit (> 0: another attempt may start)."""
        raise NotImplementedError

    def may_execute(self) -> bool:
        """Whether the next action of a plan may still run."""
        return True

    def plan(self, planner: Planner, state: np.ndarray, seed: int, remaining: float) -> PlanResult:
        """One planning attempt from `state` [S], bounded by this budget (`remaining`: as just read);
        counts its extensions. The planner's heartbeat lines (if it has one) get the budget's clock in front."""
        beat = getattr(planner, "heartbeat", None)
        if beat is not None:
            planner.heartbeat = lambda note: beat(f"planning: {self.progress_note()}, {note}")
        try:
            result = self._plan(planner, state, seed, remaining)
        finally:
            if beat is not None:
                planner.heartbeat = beat
        self.extensions_used += int(result.stats.get("extensions", 0))
        return result

    def _plan(self, planner: Planner, state: np.ndarray, seed: int, remaining: float) -> PlanResult:
        raise NotImplementedError

    def measure(self, work: Callable[[], T]) -> tuple[T, float]:
        """Run `work` -> (its result, seconds it took on the clock)."""
        t = self.clock.now()
        result = work()
        return result, self.clock.now() - t

    def count_planning(self, seconds: float) -> None:
        """Add one attempt's planning (and recovery scoring) seconds to the trial's total."""

    def seconds(self, value: float) -> float | None:
        """What a record holds for a time read on this clock (`value`, or None where planning is not timed)."""
        return value

    def planning_time(self) -> float | None:
        """The record's `planning_time`: planning and recovery scoring seconds of all attempts."""
        return self.seconds(self.planning_s)

    def time_spent(self) -> float | None:
        """The record's `time_spent`: seconds of the budget clock since the trial started."""
        return self.seconds(self.clock.now())

    def planning_note(self, seconds: float) -> str:
        """An attempt's planning time in its progress line, naming the clock ("" where planning is not timed)."""
        return f"planning {seconds:.1f} {self.clock.kind} s, "

    def progress_note(self) -> str:
        """How much of the budget is spent, in its own unit and clock, with wall seconds beside it:
        "4.2/10 robot s (wall 9 s)"."""
        return f"{self.used_note()} (wall {self.wall() - self.wall0:.0f} s)"

    def used_note(self) -> str:
        """Used/budget in the budget's unit, naming its clock."""
        raise NotImplementedError


class SecondsBudget(TrialBudget):
    """`budget_s` seconds of a timed clock (robot, wall)."""

    def remaining(self) -> float:
        return self.budget_s - self.clock.now()

    def may_execute(self) -> bool:
        return self.clock.now() < self.budget_s

    def _plan(self, planner: Planner, state: np.ndarray, seed: int, remaining: float) -> PlanResult:
        return planner.plan(state, attempt_limit(self.limits, remaining), seed=seed, clock=self.clock.now)

    def count_planning(self, seconds: float) -> None:
        self.planning_s += seconds

    def used_note(self) -> str:
        return f"{self.clock.now():.1f}/{self.budget_s:g} {self.clock.kind} s"

    def progress_note(self) -> str:
        if self.clock.kind == "wall":  # the budget's clock is the wall: no second figure
            return self.used_note()
        return super().progress_note()


class ExtensionsBudget(TrialBudget):
    """`limits.trial_extensions` tree extensions, `limits.attempt_extensions` per attempt; no clock."""

    def remaining(self) -> float:
        return self.limits.trial_extensions - self.extensions_used

    def _plan(self, planner: Planner, state: np.ndarray, seed: int, remaining: float) -> PlanResult:
        limit = int(min(self.limits.attempt_extensions, remaining))
        return planner.plan(state, math.inf, seed=seed, max_extensions=limit)

    def seconds(self, value: float) -> float | None:
        return None

    def planning_note(self, seconds: float) -> str:
        return ""

    def used_note(self) -> str:
        return f"{self.extensions_used:,}/{self.limits.trial_extensions:,} extensions"


def make_budget(clock: TrialClock, budget_s: float, limits: TrialConfig) -> TrialBudget:
    """The budget a trial with `clock` runs under: seconds on a timed clock, extensions otherwise."""
    return (SecondsBudget if clock.timed else ExtensionsBudget)(clock, budget_s, limits)
