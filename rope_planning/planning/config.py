"""Planner and trial settings: `PlannerConfig`, the per-component parts (config_parts.py) composed into
one typed, nested config (read and written through `rope_planning.typed_config`), the loader, the named
planner presets (`rope_planning/configs/planner_*.yaml`) and the one table of the flat names older files
and `--set` use; defaults from the reference (see REFERENCE.md).

Stored form (config files, run headers, trial records): `{"search": {...}, "gate": {...}, "recovery":
{...}, "trial": {...}, "mppi": {...}}`. Records before format 3 and run headers before format 4 stored
one flat mapping (`goal_bias`, `mppi_samples`, ...): `from_flat_dict` reads those through `FLAT_NAMES`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from rope_planning.errors import RopePlanningError
from rope_planning.models.config import apply_overrides
from rope_planning.planning.config_parts import (GateConfig, MppiConfig, RecoveryPolicyConfig, SearchConfig,
                                                 TrialConfig)
from rope_planning.previews import name_list, preview
from rope_planning.safe_yaml import load_yaml_file, load_yaml_text
from rope_planning.tasks import task_class, task_names
from rope_planning.typed_config import ConfigError, Wording, from_dict, leaf_paths, section_types, to_dict

WORDING = Wording(top="planner config", unknown="unknown planner setting(s): {paths} (known in {section}: {known})",
                  not_mapping="planner setting {path} must be a mapping of settings, got {value}",
                  wrong_type="planner setting {path} must be {type}, got {value}", float_name="a finite number")
PRESET_PREFIX = "planner_"  # rope_planning/configs/planner_<name>.yaml is the planner preset <name>


@dataclass(frozen=True, init=False)
class PlannerConfig:
    """Everything the plan-execute-recover loop can be tuned by: one typed part per component
    (config_parts.py). Built from parts (`PlannerConfig(search=SearchConfig(goal_bias=0.1))`) or, for
    short, from settings by their flat names (`PlannerConfig(goal_bias=0.1)`, see `FLAT_NAMES`);
    `to_dict`/`from_dict` are the nested form every file stores."""

    search: SearchConfig
    gate: GateConfig
    recovery: RecoveryPolicyConfig
    trial: TrialConfig
    mppi: MppiConfig

    def __init__(self, search: SearchConfig | None = None, gate: GateConfig | None = None,
                 recovery: RecoveryPolicyConfig | None = None, trial: TrialConfig | None = None,
                 mppi: MppiConfig | None = None, **settings: Any) -> None:
        given = {"search": search, "gate": gate, "recovery": recovery, "trial": trial, "mppi": mppi}
        unknown = sorted(set(settings) - set(FLAT_NAMES))
        if unknown:
            raise TypeError(f"PlannerConfig got unknown setting(s) {name_list(unknown)}")
        paths = {k: FLAT_NAMES[k].split(".") for k in settings}
        for part, cls in PARTS.items():
            changes = {paths[k][1]: v for k, v in settings.items() if paths[k][0] == part}
            base = given[part] or cls()
            object.__setattr__(self, part, dataclasses.replace(base, **changes) if changes else base)

    def replace(self, **changes: Any) -> PlannerConfig:
        """A copy with settings by flat name (`goal_bias=0.1`) or whole parts (`search=...`) replaced."""
        parts = {p: getattr(self, p) for p in PARTS}
        parts |= {k: changes.pop(k) for k in list(changes) if k in parts}
        return PlannerConfig(**parts, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The nested form: {"search": {...}, "gate": {...}, "recovery": {...}, "trial": {...}, "mppi": {...}}."""
        return to_dict(self)

    @classmethod
    def from_dict(cls, d: Any, base: PlannerConfig | None = None) -> PlannerConfig:
        """`base` (default: the defaults) with the settings of the nested mapping `d`; an unknown key, a
        wrong type or a bad value is refused in one line naming it (RopePlanningError)."""
        return from_dict(cls, d, base, WORDING)

    @classmethod
    def from_flat_dict(cls, d: dict[str, Any]) -> PlannerConfig:
        """The flat mapping of records before format 3 and run headers before format 4."""
        unknown = sorted(map(str, set(d) - set(FLAT_NAMES))) if isinstance(d, dict) else []
        if unknown:
            raise ConfigError(f"unknown planner setting(s): {name_list(unknown)} (in a flat config of an older file)")
        return cls.from_dict(nest_flat(d))


PARTS: dict[str, type] = section_types(PlannerConfig)  # search, gate, recovery, trial, mppi -> its class
# The flat name of each setting (older files; `--set` and keyword shorthands): its field name, except the
# settings that lost their prefix when the config became nested. The one place the flat names live.
RENAMED = {"recovery_samples": "recovery.samples", "recovery_noise": "recovery.noise",
           "mppi_samples": "mppi.samples", "mppi_horizon": "mppi.horizon", "mppi_lambda": "mppi.temperature",
           "mppi_iterations": "mppi.iterations"}
FLAT_NAMES: dict[str, str] = {path.split(".")[1]: path for path in leaf_paths(PlannerConfig)
                              if path not in RENAMED.values()} | RENAMED
assert len(FLAT_NAMES) == len(leaf_paths(PlannerConfig)), "every setting has one flat name"


def nest_flat(flat: dict[str, Any]) -> dict[str, Any]:
    """A flat mapping (`{"goal_bias": 0.1, "mppi_samples": 64}`) in the nested form, keys renamed only
    (no defaults filled); an unknown flat name is kept as it is, for the reader to refuse by name."""
    if not isinstance(flat, dict):
        return flat
    order = {path: i for i, path in enumerate(leaf_paths(PlannerConfig))}  # the nested form's order
    nested: dict[str, Any] = {}
    for key, value in sorted(flat.items(), key=lambda kv: order.get(FLAT_NAMES.get(kv[0], ""), len(order))):
        part, _, name = FLAT_NAMES.get(key, key).rpartition(".")
        (nested.setdefault(part, {}) if part else nested)[name] = value
    return nested


def planner_preset_names() -> list[str]:
    return sorted(p.name[len(PRESET_PREFIX):-5] for p in resources.files("rope_planning.configs").iterdir()
                  if p.name.startswith(PRESET_PREFIX) and p.name.endswith(".yaml"))


def _read_settings(path: Path | None, preset: str | None) -> dict[str, Any]:
    """The nested mapping of a preset and/or a file (flat names at the top are taken as `--set` takes them)."""
    data: dict[str, Any] = {}
    sources = []
    if preset is not None:
        res = resources.files("rope_planning.configs").joinpath(f"{PRESET_PREFIX}{preset}.yaml")
        if not res.is_file():
            raise RopePlanningError(f"unknown planner preset {preview(preset)} "
                                    f"(presets: {', '.join(planner_preset_names())})")
        sources.append((f"planner preset {preset}", load_yaml_text(res.read_text(), f"planner preset {preset}")))
    if path is not None:
        where = f"planner config {path}"
        sources.append((where, load_yaml_file(path, where, syntax="YAML or JSON")))
    for where, loaded in sources:
        if not isinstance(loaded, dict) or not all(isinstance(k, str) for k in loaded):
            raise RopePlanningError(f"{where}: expected a mapping of PlannerConfig settings")
        flat = {k: v for k, v in loaded.items() if k in FLAT_NAMES}
        data = _merge(_merge(data, {k: v for k, v in loaded.items() if k not in FLAT_NAMES}), nest_flat(flat))
    return data


def _merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    """`top` over `base`, section by section."""
    out = dict(base)
    for k, v in top.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_planner_config(path: str | Path | None = None, overrides: list[str] | None = None,
                        base: PlannerConfig | None = None, preset: str | None = None) -> PlannerConfig:
    """`base` (default: the defaults), then the named `preset` (rope_planning/configs/planner_<preset>.yaml),
    then the settings of a YAML or JSON file (the nested form; flat names accepted), then `key=value`
    overrides (dotted nested keys `search.goal_bias=0.1` or flat names `goal_bias=0.1`; values parsed as
    YAML, as `train` does). Unknown keys, wrong types and non-finite numbers are refused in one line
    (RopePlanningError); so are YAML aliases and files over 4 MB (`safe_yaml`), and every value a message
    shows is a bounded preview."""
    data = _read_settings(Path(path) if path is not None else None, preset)
    data = apply_overrides(data, list(overrides or []), FLAT_NAMES)  # a value that is not YAML: one line
    return PlannerConfig.from_dict(data, base)


# Disagreement (trace of the ensemble covariance, m^2) above which `ensemble-gating` rejects: the square
# of the classifier's label threshold (an ensemble spread of that size means errors of that size).
ENSEMBLE_THRESHOLDS = {n: task_class(n).label_threshold ** 2 for n in task_names() if task_class(n).label_threshold}


def ensemble_threshold(config: GateConfig, task_name: str) -> float:
    if config.ensemble_threshold is not None:
        return config.ensemble_threshold
    return ENSEMBLE_THRESHOLDS.get(task_name, 0.05 ** 2)
