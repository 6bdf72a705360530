"""What one trial records (`TrialRecord`, JSON via `to_dict`/`from_dict`), its attempts and recoveries,
and the arrays of a replay (`TrialTrace`); filled by `run_trial` (planning/trial.py).

Times in a record are seconds of its `budget_clock` (planning/trial_clock.py); under the extensions
budget the planning times are null and `execution_time` is the nominal robot time.

Record format 2 (`RECORD_FORMAT`) adds what lets a record be checked on its own and the plan-fidelity
figures of `benchmark/plan_fidelity.py`: the goal and its tolerance, the true state after every
attempt (`PlanningAttempt.state_after`), per executed action whether it touched an obstacle
(`obstacle_contacts`) and the count of overstretched actions. Format-1 records (no `record_format`
key) read back with those fields None. Format 3 stores `config` (the `PlannerConfig`) nested, `search:`,
`gate:`, `recovery:`, `trial:`, `mppi:`; an older record's flat `config` reads back in that form.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rope_planning.errors import RopePlanningError
from rope_planning.version import __version__

STOP_REASONS = ("success", "budget", "max_replans", "stuck", "sim_failure", "dropped")  # dropped: grasp failed
RECORD_FORMAT = 3  # 1: no goal, attempt states, contacts or overstretch count; 2: config flat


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
    config: dict[str, Any] = field(default_factory=dict)  # PlannerConfig.to_dict(): nested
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
        d = {k: v for k, v in d.items() if k not in ("n_attempts", "n_recoveries", "provenance")}  # derived; who ran it
        d.setdefault("record_format", 1)
        if not isinstance(d["record_format"], int) or not 1 <= d["record_format"] <= RECORD_FORMAT:
            raise RopePlanningError(f"trial record format {d['record_format']!r} is not one this version reads "
                                    f"(1..{RECORD_FORMAT})")
        d |= {k: float("inf") for k in _DISTANCES if d.get(k) is None}
        if d["record_format"] < 3 and isinstance(d.get("config"), dict):
            from rope_planning.planning.config import nest_flat  # the one table of the flat names

            d["config"] = nest_flat(d["config"])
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
