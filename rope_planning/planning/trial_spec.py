"""What one trial is asked to do: `TrialSpec` (method, budget, seed, planner settings), frozen and typed.

`run_trial`, `rope-planning plan` and the benchmark's workers take one. Its dict view (`to_dict`) uses
the names the files store: a trial record's `method`, `budget_s`, `seed`, and the nested `PlannerConfig`
form a run header keeps as `trial_config.planner_config` (and a record as `config`); `from_run_header`
and `from_record` read a spec back from those files in every format written (flat planner configs
before run-header format 4 and record format 3).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from typing import Any

from rope_planning.errors import RopePlanningError
from rope_planning.planning.config import PlannerConfig


@dataclass(frozen=True)
class TrialSpec:
    """One trial: `method` (planning/methods.py), `budget_s` (seconds of the config's budget clock;
    not used under the extensions clock), `seed` (OMPL sampling, recovery actions, the simulator's
    reset) and `config`, the planner settings (its `trial.budget_kind` names the budget clock)."""

    method: str
    budget_s: float = 180.0
    seed: int = 0
    config: PlannerConfig = field(default_factory=PlannerConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.budget_s, numbers.Real) or isinstance(self.budget_s, bool) or math.isnan(self.budget_s):
            raise RopePlanningError(f"trial budget must be a number of seconds, got {self.budget_s!r}")
        if not isinstance(self.seed, numbers.Integral) or isinstance(self.seed, bool) or self.seed < 0:
            raise RopePlanningError(f"trial seed must be an integer >= 0, got {self.seed!r}")

    @property
    def budget_clock(self) -> str:
        """What the budget counts: robot, wall or extensions (planning/trial_clock.py)."""
        return self.config.trial.budget_kind

    def replace(self, **changes: Any) -> TrialSpec:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """{"method", "budget_s", "seed", "planner_config": the nested PlannerConfig form}."""
        return {"method": self.method, "budget_s": self.budget_s, "seed": self.seed,
                "planner_config": self.config.to_dict()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrialSpec:
        try:
            return cls(str(d["method"]), d["budget_s"], d["seed"], PlannerConfig.from_dict(d["planner_config"]))
        except (KeyError, TypeError) as e:
            raise RopePlanningError(f"trial spec without a usable {e}") from None

    @classmethod
    def from_run_header(cls, header: dict[str, Any], method: str, seed: int) -> TrialSpec:
        """The spec a benchmark run (its run.json `header`) ran `method` with at trial seed `seed` (a
        trial line's `seed`): the run's budget and resolved planner config."""
        planner = (header.get("trial_config") or {}).get("planner_config")
        if not isinstance(planner, dict) or "budget_s" not in header:
            raise RopePlanningError(f"run header of trial function {header.get('trial_function')!r} holds no "
                                    "budget and planner config")
        flat = isinstance(header.get("format"), int) and header["format"] < 4  # run_header.RUN_FORMAT 4: nested
        return cls(method, header["budget_s"], seed,
                   PlannerConfig.from_flat_dict(planner) if flat else PlannerConfig.from_dict(planner))

    @classmethod
    def from_record(cls, record: dict[str, Any]) -> TrialSpec:
        """The spec a trial record (`TrialRecord.to_dict()`) was run with."""
        try:
            flat = record.get("record_format", 1) < 3  # trial_record.RECORD_FORMAT 3: nested
            read = PlannerConfig.from_flat_dict if flat else PlannerConfig.from_dict
            return cls(str(record["method"]), record["budget_s"], record["seed"], read(record["config"]))
        except (KeyError, TypeError) as e:
            raise RopePlanningError(f"trial record without a usable {e}") from None
