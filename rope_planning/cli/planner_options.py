"""Planner settings on the command line, shared by `plan`, `demo` and `benchmark`.

`--preset NAME` (a named planner preset, rope_planning/configs/planner_NAME.yaml), `--config FILE`
(YAML or JSON, the nested `PlannerConfig` form), `--set KEY=VALUE ...` (a dotted setting,
`search.goal_bias=0.1`, or its flat name, `goal_bias=0.1`: planning/config.py's `FLAT_NAMES`; values
parsed as YAML, as `train`'s overrides) and `--budget-clock` resolve, in that order over the defaults,
to one `PlannerConfig`: what every trial runs with and what a benchmark's run header stores. Unknown
keys, wrong types and non-finite numbers are refused in one line.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rope_planning.cli.arg_types import MAX_SCENE_BYTES, input_file
from rope_planning.errors import RopePlanningError
from rope_planning.planning.config import PlannerConfig, load_planner_config, planner_preset_names
from rope_planning.planning.trial_clock import CLOCK_KINDS

BUDGET_CLOCK_HELP = ("what --budget counts: robot = CPU seconds of planning and recovery scoring plus each executed "
                     "action's nominal duration (dragging 1 s, dual: gripper displacement at 0.1 m/s), which machine "
                     "load does not change; wall = wall-clock seconds of planning plus simulation; extensions = no "
                     "clock: each attempt stops after attempt_extensions, a trial after trial_extensions tree "
                     "extensions, so a seed gives the same record byte for byte (--budget unused) "
                     "(default: the config's budget_kind, robot)")


def add_config_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", choices=planner_preset_names(), default=None, metavar="NAME",
                   help=f"named planner settings, applied first ({', '.join(planner_preset_names())}: "
                        "rope_planning/configs/planner_NAME.yaml); default: none, the built-in defaults")
    p.add_argument("--config", type=input_file(MAX_SCENE_BYTES), metavar="FILE",
                   help="planner settings file, applied after --preset: a YAML or JSON mapping of sections "
                        "search, gate, recovery, trial, mppi (see docs/planning.md); default: none")
    p.add_argument("--set", dest="overrides", nargs="+", action="extend", default=[], metavar="KEY=VALUE",
                   help="planner setting overrides, applied after --config, e.g. --set search.goal_bias=0.1 "
                        "trial.attempt_time_s=30 search.planner=KPIECE1 (a dotted PlannerConfig setting, or its "
                        "flat name: goal_bias=0.1; default: none)")
    p.add_argument("--budget-clock", choices=CLOCK_KINDS, default=None, help=BUDGET_CLOCK_HELP)


def resolve_planner_config(args: argparse.Namespace, flags: dict[str, Any] | None = None) -> PlannerConfig:
    """Defaults <- --preset <- --config file <- `flags` (settings named options asked for, e.g.
    {"search.planner": "EST"}) <- --budget-clock <- --set KEY=VALUE. A --budget-clock that a --set
    budget_kind contradicts is refused."""
    path: Path | None = getattr(args, "config", None)
    overrides = [f"{k}={v}" for k, v in (flags or {}).items()]
    clock = getattr(args, "budget_clock", None)
    if clock is not None:
        overrides.append(f"trial.budget_kind={clock}")
    overrides += list(getattr(args, "overrides", None) or [])
    config = load_planner_config(path, overrides, preset=getattr(args, "preset", None))
    if clock is not None and config.trial.budget_kind != clock:
        raise RopePlanningError(f"--budget-clock {clock} and --set budget_kind={config.trial.budget_kind} disagree; "
                                "give one of them")
    return config
