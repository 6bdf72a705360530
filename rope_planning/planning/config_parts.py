"""One typed, frozen settings object per planning component; `PlannerConfig` (config.py) composes them.

SearchConfig: the tree search (OMPL planners, batched RRT, the gated extender). GateConfig: the
transition gates. RecoveryPolicyConfig: the learned recovery policy (the recovery network's training
config is models/config.py's RecoveryModelConfig). TrialConfig: the plan-execute-recover
loop and its budget (planning/trial_clock.py). MppiConfig: the MPPI planner. Units: seconds and metres.
Each validates itself on construction and refuses bad values in one line (RopePlanningError).
"""

from __future__ import annotations

from dataclasses import dataclass

from rope_planning.errors import RopePlanningError
from rope_planning.planning.trial_clock import CLOCK_KINDS
from rope_planning.previews import preview
from rope_planning.tasks import Task

OMPL_PLANNERS = ("RRT", "KPIECE1", "EST")  # the OMPL control planners offered
# and the batched RRT in numpy (planning/batched_rrt.py): many children per model call
PLANNER_NAMES = OMPL_PLANNERS + ("batched_rrt",)
# Known to OMPL but not offered, with the reason (refused in one line naming it).
NOT_OFFERED_PLANNERS = {"SST": "ompl 2.0.1's Python bindings declare control.SST without a constructor"}
LEGACY_BUDGET_KINDS = {"time": "wall"}  # older configs and run headers


def _check_positive(obj: object, strict: tuple[str, ...] = (), nonneg: tuple[str, ...] = (),
                    at_least_one: tuple[str, ...] = (), section: str = "") -> None:
    """Refuse the first setting out of range, named `section.name` (section: where a bare name is ambiguous)."""
    where = f"{section}." if section else ""
    for name in strict:
        if not getattr(obj, name) > 0:
            raise RopePlanningError(f"{where}{name} must be > 0, got {preview(getattr(obj, name))}")
    for name in nonneg:
        if not getattr(obj, name) >= 0:
            raise RopePlanningError(f"{where}{name} must be >= 0, got {preview(getattr(obj, name))}")
    for name in at_least_one:
        if getattr(obj, name) < 1:
            raise RopePlanningError(f"{where}{name} must be >= 1, got {preview(getattr(obj, name))}")


@dataclass(frozen=True)
class SearchConfig:
    """The tree search: which planner, how it samples, extends and measures distance."""

    # OMPL control planner RRT, KPIECE1, EST (SST: not constructible in ompl 2.0.1), or batched_rrt
    planner: str = "RRT"
    max_consecutive_rejections: int = 32  # "not progressing" after this many rejected extensions in a row
    goal_bias: float = 0.05
    # k controls evaluated in one batched model call per extension; measured slower than k = 1 to a plan
    # (docs/performance.md), kept as an option
    candidates_per_extension: int = 1
    batch_size: int = 64  # batched_rrt: samples (extensions) per round at most, one model and one gate call a round
    # batched_rrt: a round also has at most this fraction of the tree's vertices as samples (at least 8), so the
    # tree a round sees is never far behind a sequential RRT's; 0: every round batch_size (docs/performance.md)
    batch_tree_fraction: float = 0.25
    min_control_steps: int = 1  # one OMPL control lasts this many task actions ...
    max_control_steps: int = 1  # ... up to this many (candidates > 1 needs max_control_steps == 1)
    rope_bounds_margin: float | None = None  # rope-point state bounds = workspace +- this (None: rope length)
    # distance metric weight of the rope points relative to the gripper(s); OMPL uses plain Euclidean
    # distance, so the planner works in coordinates scaled by these weights
    rope_weight: float = 0.3
    clearance_resolution: float = 0.01  # m, cell size of the gripper clearance map
    tree_edges_kept: int = 3000  # search-tree edges kept per attempt for the replay

    def __post_init__(self) -> None:
        if self.planner in NOT_OFFERED_PLANNERS:
            raise RopePlanningError(f"planner {self.planner} is not offered: {NOT_OFFERED_PLANNERS[self.planner]}; "
                                    f"use {', '.join(PLANNER_NAMES)}")
        if self.planner not in PLANNER_NAMES:
            raise RopePlanningError(f"unknown planner {preview(self.planner)} (choose from {', '.join(PLANNER_NAMES)})")
        if self.max_consecutive_rejections < 1 or self.candidates_per_extension < 1:
            raise RopePlanningError("max_consecutive_rejections and candidates_per_extension must be >= 1")
        if not 1 <= self.min_control_steps <= self.max_control_steps:
            raise RopePlanningError("need 1 <= min_control_steps <= max_control_steps")
        if self.candidates_per_extension > 1 and self.max_control_steps > 1:
            raise RopePlanningError("candidates_per_extension > 1 needs max_control_steps == 1 "
                                    "(a candidate replaces the control of a one-step edge)")
        if self.batch_size < 1:
            raise RopePlanningError(f"batch_size must be >= 1, got {preview(self.batch_size)}")
        if not 0.0 <= self.batch_tree_fraction <= 1.0:
            raise RopePlanningError(f"batch_tree_fraction must be in [0, 1], got {preview(self.batch_tree_fraction)}")
        if self.planner == "batched_rrt" and (self.candidates_per_extension > 1 or self.max_control_steps > 1):
            raise RopePlanningError("planner batched_rrt grows one-step edges from one control per sample: it "
                                    "needs candidates_per_extension == 1 and max_control_steps == 1 (batch_size "
                                    "sets its batch)")
        if not 0.0 <= self.goal_bias <= 1.0:
            raise RopePlanningError(f"goal_bias must be in [0, 1], got {preview(self.goal_bias)}")
        _check_positive(self, strict=("rope_weight", "clearance_resolution"), nonneg=("tree_edges_kept",))


@dataclass(frozen=True)
class GateConfig:
    """The transition gates (planning/transition_gates.py)."""

    accept_threshold: float = Task.accept_threshold  # a transition is rejected when p(reliable) <= this
    ensemble_threshold: float | None = None  # m^2 of disagreement; None: task default (config.py)

    def __post_init__(self) -> None:
        if not 0.0 <= self.accept_threshold < 1.0:
            raise RopePlanningError(f"accept_threshold must be in [0, 1), got {preview(self.accept_threshold)}")


@dataclass(frozen=True)
class RecoveryPolicyConfig:
    """The learned recovery policy (planning/recovery_policy.py)."""

    samples: int = 32  # candidate actions scored per recovery
    noise: float = 0.02  # std of the noise added to recovery scores

    def __post_init__(self) -> None:
        _check_positive(self, nonneg=("noise",), at_least_one=("samples",), section="recovery")


@dataclass(frozen=True)
class TrialConfig:
    """The plan-execute-recover loop and what bounds it (planning/trial.py, planning/trial_clock.py)."""

    attempt_time_s: float = 60.0  # planning limit of one attempt (s of the budget clock; also capped by the budget)
    # budget an attempt leaves for executing its plan (robot clock: 1 s per dragging action; wall: ~10 ms)
    execution_reserve_s: float = 2.0
    # What bounds a trial (planning/trial_clock.py). "robot": CPU seconds of planning and recovery
    # scoring plus the nominal duration of every executed action (Task.action_robot_seconds), which
    # machine load does not change; "wall": wall-clock seconds of planning plus simulation ("time" in
    # older configs). Both: attempt_time_s per attempt, run_trial's budget_s per trial.
    # "extensions": counts only, so a seed gives the same trial, byte for byte: an attempt stops after
    # attempt_extensions tree extensions (MPPI: model calls), a trial once its attempts used
    # trial_extensions; budget_s is then not used. Gated RRT runs ~1,000 extensions/s.
    budget_kind: str = "robot"
    attempt_extensions: int = 60_000
    trial_extensions: int = 180_000
    max_replans: int = 500  # hard cap on planning attempts per trial (MPPI: one per executed action)
    max_stuck_replans: int = 20  # methods without recovery give up after this many not-progressing attempts in a row

    def __post_init__(self) -> None:
        object.__setattr__(self, "budget_kind", LEGACY_BUDGET_KINDS.get(self.budget_kind, self.budget_kind))
        if self.budget_kind not in CLOCK_KINDS:
            raise RopePlanningError(f"unknown budget_kind {preview(self.budget_kind)} "
                                    f"(choose from {', '.join(CLOCK_KINDS)})")
        if self.attempt_extensions < 1 or self.trial_extensions < 1:
            raise RopePlanningError("attempt_extensions and trial_extensions must be >= 1")
        _check_positive(self, strict=("attempt_time_s",), nonneg=("execution_reserve_s",),
                        at_least_one=("max_replans", "max_stuck_replans"))


@dataclass(frozen=True)
class MppiConfig:
    """The MPPI planner (planning/mppi_planner.py)."""

    samples: int = 256  # sampled control sequences per pass
    horizon: int = 12  # actions per sequence
    temperature: float = 0.05  # MPPI's lambda
    iterations: int = 3  # optimisation passes before each executed action
    collision_penalty: float = 10.0  # cost per metre of penetration

    def __post_init__(self) -> None:
        _check_positive(self, strict=("temperature",), nonneg=("collision_penalty",),
                        at_least_one=("samples", "horizon", "iterations"), section="mppi")
