"""Planner and trial settings: one typed dataclass, defaults from the reference (see REFERENCE.md)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from rope_planning.errors import RopePlanningError
from rope_planning.models.config import _check_types as check_field_types  # the rules `train` applies
from rope_planning.models.config import apply_overrides
from rope_planning.tasks import Task, task_class, task_names

OMPL_PLANNERS = ("RRT", "KPIECE1", "EST")  # the OMPL control planners offered
# and the batched RRT in numpy (planning/batched_rrt.py): many children per model call
PLANNER_NAMES = OMPL_PLANNERS + ("batched_rrt",)
# Known to OMPL but not offered, with the reason (refused in one line naming it).
NOT_OFFERED_PLANNERS = {"SST": "ompl 2.0.1's Python bindings declare control.SST without a constructor"}
BUDGET_KINDS = ("robot", "wall", "extensions")  # planning/trial_clock.py
LEGACY_BUDGET_KINDS = {"time": "wall"}  # older configs and run headers


@dataclass
class PlannerConfig:
    """Everything the plan-execute-recover loop can be tuned by. Units: seconds and metres."""

    # OMPL control planner RRT, KPIECE1, EST (SST: not constructible in ompl 2.0.1), or batched_rrt
    planner: str = "RRT"
    accept_threshold: float = Task.accept_threshold  # a transition is rejected when p(reliable) <= this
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
    rope_bounds_margin: float | None = None  # rope-point state bounds = workspace +- this (None: rope length)
    # distance metric weight of the rope points relative to the gripper(s); OMPL uses plain Euclidean
    # distance, so the planner works in coordinates scaled by these weights
    rope_weight: float = 0.3
    clearance_resolution: float = 0.01  # m, cell size of the gripper clearance map
    ensemble_threshold: float | None = None  # m^2 of disagreement; None: task default below
    recovery_samples: int = 32
    recovery_noise: float = 0.02  # std of the noise added to recovery scores
    max_replans: int = 500  # hard cap on planning attempts per trial (MPPI: one per executed action)
    max_stuck_replans: int = 20  # methods without recovery give up after this many not-progressing attempts in a row
    tree_edges_kept: int = 3000  # search-tree edges kept per attempt for the replay
    mppi_samples: int = 256
    mppi_horizon: int = 12
    mppi_lambda: float = 0.05
    mppi_iterations: int = 3  # MPPI optimisation passes before each executed action
    collision_penalty: float = 10.0  # MPPI cost per metre of penetration

    def __post_init__(self) -> None:
        if self.planner in NOT_OFFERED_PLANNERS:
            raise RopePlanningError(f"planner {self.planner} is not offered: {NOT_OFFERED_PLANNERS[self.planner]}; "
                                    f"use {', '.join(PLANNER_NAMES)}")
        if self.planner not in PLANNER_NAMES:
            raise RopePlanningError(f"unknown planner {self.planner!r} (choose from {', '.join(PLANNER_NAMES)})")
        if not 0.0 <= self.accept_threshold < 1.0:
            raise RopePlanningError(f"accept_threshold must be in [0, 1), got {self.accept_threshold}")
        if self.max_consecutive_rejections < 1 or self.candidates_per_extension < 1:
            raise RopePlanningError("max_consecutive_rejections and candidates_per_extension must be >= 1")
        if not 1 <= self.min_control_steps <= self.max_control_steps:
            raise RopePlanningError("need 1 <= min_control_steps <= max_control_steps")
        if self.candidates_per_extension > 1 and self.max_control_steps > 1:
            raise RopePlanningError("candidates_per_extension > 1 needs max_control_steps == 1 "
                                    "(a candidate replaces the control of a one-step edge)")
        if self.batch_size < 1:
            raise RopePlanningError(f"batch_size must be >= 1, got {self.batch_size}")
        if not 0.0 <= self.batch_tree_fraction <= 1.0:
            raise RopePlanningError(f"batch_tree_fraction must be in [0, 1], got {self.batch_tree_fraction}")
        if self.planner == "batched_rrt" and (self.candidates_per_extension > 1 or self.max_control_steps > 1):
            raise RopePlanningError("planner batched_rrt grows one-step edges from one control per sample: it "
                                    "needs candidates_per_extension == 1 and max_control_steps == 1 (batch_size "
                                    "sets its batch)")
        self.budget_kind = LEGACY_BUDGET_KINDS.get(self.budget_kind, self.budget_kind)
        if self.budget_kind not in BUDGET_KINDS:
            raise RopePlanningError(f"unknown budget_kind {self.budget_kind!r} (choose from {', '.join(BUDGET_KINDS)})")
        if self.attempt_extensions < 1 or self.trial_extensions < 1:
            raise RopePlanningError("attempt_extensions and trial_extensions must be >= 1")
        if not 0.0 <= self.goal_bias <= 1.0:
            raise RopePlanningError(f"goal_bias must be in [0, 1], got {self.goal_bias}")
        for name in ("attempt_time_s", "rope_weight", "clearance_resolution", "mppi_lambda"):
            if not getattr(self, name) > 0:
                raise RopePlanningError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("execution_reserve_s", "recovery_noise", "collision_penalty", "tree_edges_kept"):
            if not getattr(self, name) >= 0:
                raise RopePlanningError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("recovery_samples", "max_replans", "max_stuck_replans", "mppi_samples", "mppi_horizon",
                     "mppi_iterations"):
            if getattr(self, name) < 1:
                raise RopePlanningError(f"{name} must be >= 1, got {getattr(self, name)}")

    def replace(self, **changes: Any) -> PlannerConfig:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PlannerConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise RopePlanningError(f"unknown planner setting(s): {', '.join(unknown)} "
                                    f"(known: {', '.join(sorted(known))})")
        try:
            check_field_types(cls, d, "")
        except RopePlanningError as e:  # "config goal_bias must be float, got 'nan'"
            why = str(e).removeprefix("config ").replace("must be float,", "must be a finite number,")
            raise RopePlanningError(f"planner setting {why}") from None
        return cls(**d)


def load_planner_config(path: str | Path | None = None, overrides: list[str] | None = None,
                        base: PlannerConfig | None = None) -> PlannerConfig:
    """`base` (default: the defaults), then the settings of a YAML or JSON file of PlannerConfig fields
    (a mapping), then `key=value` overrides (values parsed as YAML, as `train` does). Unknown keys,
    wrong types and non-finite numbers are refused in one line (RopePlanningError)."""
    data = (base or PlannerConfig()).to_dict()
    if path is not None:
        path = Path(path)
        try:
            loaded = yaml.safe_load(path.read_text())
        except (OSError, UnicodeDecodeError) as e:
            raise RopePlanningError(f"planner config {path}: cannot read it ({e})") from None
        except yaml.YAMLError as e:
            raise RopePlanningError(f"planner config {path}: not valid YAML or JSON "
                                    f"({' '.join(str(e).split())})") from None
        if not isinstance(loaded, dict) or not all(isinstance(k, str) for k in loaded):
            raise RopePlanningError(f"planner config {path}: expected a mapping of PlannerConfig settings")
        data |= loaded
    try:
        data = apply_overrides(data, list(overrides or []))
    except yaml.YAMLError as e:
        raise RopePlanningError(f"planner setting override(s) {list(overrides or [])}: not valid YAML "
                                f"({' '.join(str(e).split())})") from None
    return PlannerConfig.from_dict(data)


# Disagreement (trace of the ensemble covariance, m^2) above which `ensemble-gating` rejects: the square
# of the classifier's label threshold (an ensemble spread of that size means errors of that size).
ENSEMBLE_THRESHOLDS = {n: task_class(n).label_threshold ** 2 for n in task_names() if task_class(n).label_threshold}


def ensemble_threshold(config: PlannerConfig, task_name: str) -> float:
    if config.ensemble_threshold is not None:
        return config.ensemble_threshold
    return ENSEMBLE_THRESHOLDS.get(task_name, 0.05 ** 2)
