"""Planner and trial settings: the per-component parts composed into one `PlannerConfig`, its flat view
for files, overrides and records, and the loader; defaults from the reference (see REFERENCE.md)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rope_planning.errors import RopePlanningError
from rope_planning.models.config import _check_types as check_field_types  # the rules `train` applies
from rope_planning.models.config import apply_overrides
from rope_planning.planning.config_parts import (GateConfig, MppiConfig, RecoveryConfig, SearchConfig,
                                                 TrialConfig)
from rope_planning.previews import name_list
from rope_planning.safe_yaml import load_yaml_file
from rope_planning.tasks import task_class, task_names

# The flat view's keys, in the order run headers and trial records have always stored them.
FLAT_ORDER = ("planner", "accept_threshold", "max_consecutive_rejections", "goal_bias", "candidates_per_extension",
              "batch_size", "batch_tree_fraction", "min_control_steps", "max_control_steps", "attempt_time_s",
              "execution_reserve_s", "budget_kind", "attempt_extensions", "trial_extensions", "rope_bounds_margin",
              "rope_weight", "clearance_resolution", "ensemble_threshold", "recovery_samples", "recovery_noise",
              "max_replans", "max_stuck_replans", "tree_edges_kept", "mppi_samples", "mppi_horizon", "mppi_lambda",
              "mppi_iterations", "collision_penalty")
PARTS = {"search": SearchConfig, "gate": GateConfig, "recovery": RecoveryConfig, "trial": TrialConfig,
         "mppi": MppiConfig}
# flat setting name -> the part that owns it
OWNER = {f.name: part for part, cls in PARTS.items() for f in dataclasses.fields(cls)}
assert sorted(OWNER) == sorted(FLAT_ORDER), "every part field has one place in the flat view"


@dataclass(frozen=True, init=False)
class PlannerConfig:
    """Everything the plan-execute-recover loop can be tuned by: one typed part per component
    (config_parts.py). Built from parts, or from flat settings (`PlannerConfig(goal_bias=0.1)`, each
    routed to the part that owns it); `to_flat_dict`/`from_flat_dict` are the flat view that config
    files, `--set` overrides, run headers and trial records use."""

    search: SearchConfig
    gate: GateConfig
    recovery: RecoveryConfig
    trial: TrialConfig
    mppi: MppiConfig

    def __init__(self, search: SearchConfig | None = None, gate: GateConfig | None = None,
                 recovery: RecoveryConfig | None = None, trial: TrialConfig | None = None,
                 mppi: MppiConfig | None = None, **flat: Any) -> None:
        given = {"search": search, "gate": gate, "recovery": recovery, "trial": trial, "mppi": mppi}
        unknown = sorted(set(flat) - set(OWNER))
        if unknown:
            raise TypeError(f"PlannerConfig got unknown setting(s) {name_list(unknown)}")
        for part, cls in PARTS.items():
            changes = {k: v for k, v in flat.items() if OWNER[k] == part}
            base = given[part] or cls()
            object.__setattr__(self, part, dataclasses.replace(base, **changes) if changes else base)

    def replace(self, **changes: Any) -> PlannerConfig:
        """A copy with flat settings (`goal_bias=0.1`) or whole parts (`search=...`) replaced."""
        parts = {p: getattr(self, p) for p in PARTS}
        parts |= {k: changes.pop(k) for k in list(changes) if k in PARTS}
        return PlannerConfig(**parts, **changes)

    def to_flat_dict(self) -> dict[str, Any]:
        parts = {p: dataclasses.asdict(getattr(self, p)) for p in PARTS}
        return {k: parts[OWNER[k]][k] for k in FLAT_ORDER}

    to_dict = to_flat_dict  # what run headers and trial records store

    @classmethod
    def from_flat_dict(cls, d: dict[str, Any]) -> PlannerConfig:
        known = set(FLAT_ORDER)
        unknown = sorted(map(str, set(d) - known))
        if unknown:
            raise RopePlanningError(f"unknown planner setting(s): {name_list(unknown)} "
                                    f"(known: {', '.join(sorted(known))})")
        for key, value in d.items():
            try:
                check_field_types(PARTS[OWNER[key]], {key: value}, "")
            except RopePlanningError as e:  # "config goal_bias must be float, got 'nan'"
                why = str(e).removeprefix("config ").replace("must be float,", "must be a finite number,")
                raise RopePlanningError(f"planner setting {why}") from None
        return cls(**d)

    from_dict = from_flat_dict


def load_planner_config(path: str | Path | None = None, overrides: list[str] | None = None,
                        base: PlannerConfig | None = None) -> PlannerConfig:
    """`base` (default: the defaults), then the settings of a YAML or JSON file of PlannerConfig fields
    (a mapping), then `key=value` overrides (values parsed as YAML, as `train` does). Unknown keys,
    wrong types and non-finite numbers are refused in one line (RopePlanningError); so are YAML
    aliases and files over 4 MB (`safe_yaml`), and every value a message shows is a bounded preview."""
    data = (base or PlannerConfig()).to_flat_dict()
    if path is not None:
        path = Path(path)
        loaded = load_yaml_file(path, f"planner config {path}", syntax="YAML or JSON")
        if not isinstance(loaded, dict) or not all(isinstance(k, str) for k in loaded):
            raise RopePlanningError(f"planner config {path}: expected a mapping of PlannerConfig settings")
        data |= loaded
    data = apply_overrides(data, list(overrides or []))  # a value that is not YAML: one line naming it
    return PlannerConfig.from_flat_dict(data)


# Disagreement (trace of the ensemble covariance, m^2) above which `ensemble-gating` rejects: the square
# of the classifier's label threshold (an ensemble spread of that size means errors of that size).
ENSEMBLE_THRESHOLDS = {n: task_class(n).label_threshold ** 2 for n in task_names() if task_class(n).label_threshold}


def ensemble_threshold(config: GateConfig, task_name: str) -> float:
    if config.ensemble_threshold is not None:
        return config.ensemble_threshold
    return ENSEMBLE_THRESHOLDS.get(task_name, 0.05 ** 2)
