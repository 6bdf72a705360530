"""Planner settings on the command line, shared by `plan`, `demo` and `benchmark`.

`--config FILE` (YAML or JSON mapping of `PlannerConfig` fields), `--set KEY=VALUE ...` (any
planner setting; values parsed as YAML, as `train`'s overrides) and `--budget-clock` resolve, in
that order over the defaults, to one `PlannerConfig`: what every trial runs with and what a
benchmark's run header stores. Unknown keys, wrong types and non-finite numbers are refused in one
line.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rope_planning.cli.arg_types import MAX_SCENE_BYTES, input_file
from rope_planning.errors import RopePlanningError
from rope_planning.planning.config import PlannerConfig, load_planner_config
from rope_planning.planning.config_parts import BUDGET_KINDS

BUDGET_CLOCK_HELP = ("what --budget counts: robot = CPU seconds of planning and recovery scoring plus each executed "
                     "action's nominal duration (dragging 1 s, dual: gripper displacement at 0.1 m/s), which machine "
                     "load does not change; wall = wall-clock seconds of planning plus simulation; extensions = no "
                     "clock: each attempt stops after attempt_extensions, a trial after trial_extensions tree "
                     "extensions, so a seed gives the same record byte for byte (--budget unused) "
                     "(default: the config's budget_kind, robot)")


def add_config_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=input_file(MAX_SCENE_BYTES), metavar="FILE",
                   help="planner settings file: a YAML or JSON mapping of PlannerConfig fields (see docs/planning.md); "
                        "default: none, the built-in defaults")
    p.add_argument("--set", dest="overrides", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                   help="planner setting overrides, applied after --config, e.g. --set goal_bias=0.1 "
                        "attempt_time_s=30 planner=KPIECE1 (any PlannerConfig field; default: none)")
    p.add_argument("--budget-clock", choices=BUDGET_KINDS, default=None, help=BUDGET_CLOCK_HELP)


def resolve_planner_config(args: argparse.Namespace, flags: dict[str, Any] | None = None) -> PlannerConfig:
    """Defaults <- --config file <- `flags` (settings named options asked for, e.g. {"planner": "EST"})
    <- --budget-clock <- --set KEY=VALUE. A --budget-clock that a --set budget_kind contradicts is refused."""
    path: Path | None = getattr(args, "config", None)
    overrides = [f"{k}={v}" for k, v in (flags or {}).items()]
    clock = getattr(args, "budget_clock", None)
    if clock is not None:
        overrides.append(f"budget_kind={clock}")
    overrides += list(getattr(args, "overrides", None) or [])
    config = load_planner_config(path, overrides)
    if clock is not None and config.trial.budget_kind != clock:
        raise RopePlanningError(f"--budget-clock {clock} and --set budget_kind={config.trial.budget_kind} disagree; "
                                "give one of them")
    return config
