"""PlannerConfig is composed of one frozen part per component; its flat view (config files, --set,
run headers, trial records) is unchanged, byte for byte, so a run folder written before still resumes."""

import argparse
import dataclasses
import json
from pathlib import Path

import pytest

from rope_planning.benchmark.run_header import FIXED_SETTINGS, RUN_MANIFEST, merge_header
from rope_planning.cli.planner_options import resolve_planner_config
from rope_planning.errors import RopePlanningError
from rope_planning.planning import (GateConfig, MppiConfig, PlannerConfig, RecoveryConfig, SearchConfig, TrialConfig,
                                    load_planner_config)
from rope_planning.planning.config import FLAT_ORDER

RUN = Path(__file__).resolve().parents[1] / "docs" / "results" / "full" / "dragging" / RUN_MANIFEST


def test_flat_settings_go_to_the_part_that_owns_them():
    config = PlannerConfig(goal_bias=0.2, accept_threshold=0.4, recovery_samples=8, max_replans=3, mppi_horizon=5)
    assert config.search == SearchConfig(goal_bias=0.2)
    assert config.gate == GateConfig(accept_threshold=0.4)
    assert config.recovery == RecoveryConfig(recovery_samples=8)
    assert config.trial == TrialConfig(max_replans=3)
    assert config.mppi == MppiConfig(mppi_horizon=5)
    assert config.replace(goal_bias=0.3).search.goal_bias == 0.3 and config.search.goal_bias == 0.2
    assert config.replace(trial=TrialConfig(budget_kind="extensions")).trial.max_replans == 500
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.search.goal_bias = 0.5  # type: ignore[misc]
    with pytest.raises(TypeError, match="no_such_setting"):
        PlannerConfig(no_such_setting=1)


def test_flat_view_round_trips_in_the_stored_order():
    config = load_planner_config(overrides=["planner=EST", "ensemble_threshold=0.001", "budget_kind=time"])
    flat = config.to_flat_dict()
    assert tuple(flat) == FLAT_ORDER
    assert flat["planner"] == "EST" and flat["budget_kind"] == "wall"
    assert PlannerConfig.from_flat_dict(flat) == config
    with pytest.raises(RopePlanningError, match="planner setting goal_bias must be a finite number"):
        PlannerConfig.from_flat_dict({"goal_bias": float("nan")})
    with pytest.raises(RopePlanningError, match="unknown planner setting"):
        PlannerConfig.from_flat_dict({"search": {}})


def test_a_run_header_written_before_resumes_with_the_same_command(tmp_path):
    """docs/results/full/dragging/run.json (a benchmark run with the default settings) is what the
    same command resolves to now: the same bytes, and merge_header accepts it."""
    header = json.loads(RUN.read_text())
    args = argparse.Namespace(config=None, overrides=[], budget_clock=None)
    config = resolve_planner_config(args)
    stored = header["trial_config"]["planner_config"]
    assert json.dumps(config.to_flat_dict(), indent=1) == json.dumps(stored, indent=1)
    (tmp_path / RUN_MANIFEST).write_text(RUN.read_text())
    asked = {k: header[k] for k in FIXED_SETTINGS if k not in ("format", "package_version")}
    asked |= {"methods": header["methods"], "n_scenes": header["n_scenes"],
              "trial_config": {**header["trial_config"], "planner_config": config.to_flat_dict()}}
    assert merge_header(tmp_path, asked, ("trials.jsonl",))["trial_config"]["planner_config"] == stored
    other = {**asked, "trial_config": {**asked["trial_config"],
                                       "planner_config": config.replace(goal_bias=0.1).to_flat_dict()}}
    with pytest.raises(RopePlanningError, match="goal_bias is 0.05 there, 0.1 now"):
        merge_header(tmp_path, other, ("trials.jsonl",))
