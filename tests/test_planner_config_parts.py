"""PlannerConfig is composed of one frozen part per component and stored nested (config files, --set,
run headers, trial records); the flat form older files hold reads back through the one table of flat
names, so a run folder written before still resumes, compared setting by setting."""

import argparse
import dataclasses
import json
from pathlib import Path

import pytest

from rope_planning.benchmark.run_header import FIXED_SETTINGS, RUN_FORMAT, RUN_MANIFEST, merge_header
from rope_planning.cli.main import main
from rope_planning.cli.planner_options import resolve_planner_config
from rope_planning.errors import RopePlanningError
from rope_planning.planning import (CLOCK_KINDS, GateConfig, MppiConfig, PlannerConfig, RecoveryPolicyConfig,
                                    SearchConfig, TrialConfig, load_planner_config)
from rope_planning.planning.config import FLAT_NAMES, RENAMED, nest_flat, planner_preset_names
from rope_planning.planning.trial_clock import make_clock
from rope_planning.typed_config import leaf_paths

RUN = Path(__file__).resolve().parents[1] / "docs" / "results" / "full" / "dragging" / RUN_MANIFEST


def test_settings_by_flat_name_go_to_the_part_that_owns_them():
    config = PlannerConfig(goal_bias=0.2, accept_threshold=0.4, recovery_samples=8, max_replans=3, mppi_horizon=5)
    assert config.search == SearchConfig(goal_bias=0.2)
    assert config.gate == GateConfig(accept_threshold=0.4)
    assert config.recovery == RecoveryPolicyConfig(samples=8)
    assert config.trial == TrialConfig(max_replans=3)
    assert config.mppi == MppiConfig(horizon=5)
    assert config.replace(goal_bias=0.3).search.goal_bias == 0.3 and config.search.goal_bias == 0.2
    assert config.replace(trial=TrialConfig(budget_kind="extensions")).trial.max_replans == 500
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.search.goal_bias = 0.5  # type: ignore[misc]
    with pytest.raises(TypeError, match="no_such_setting"):
        PlannerConfig(no_such_setting=1)
    with pytest.raises(TypeError, match="samples"):  # the bare new name is ambiguous (recovery, mppi)
        PlannerConfig(samples=1)


def test_nested_form_round_trips_in_field_order():
    config = load_planner_config(overrides=["search.planner=EST", "gate.ensemble_threshold=0.001",
                                            "trial.budget_kind=time", "mppi.temperature=0.1"])
    nested = config.to_dict()
    assert list(nested) == ["search", "gate", "recovery", "trial", "mppi"]
    assert list(nested["mppi"]) == ["samples", "horizon", "temperature", "iterations", "collision_penalty"]
    assert nested["search"]["planner"] == "EST" and nested["trial"]["budget_kind"] == "wall"
    assert PlannerConfig.from_dict(json.loads(json.dumps(nested))) == config
    with pytest.raises(RopePlanningError, match=r"^planner setting search.goal_bias must be a finite number, got nan$"):
        PlannerConfig.from_dict({"search": {"goal_bias": float("nan")}})
    with pytest.raises(RopePlanningError, match=r"^unknown planner setting\(s\): goal_bias \(known in planner config: "
                                                r"search, gate, recovery, trial, mppi\)$"):
        PlannerConfig.from_dict({"goal_bias": 0.1})  # the nested reader takes no flat names
    with pytest.raises(RopePlanningError, match=r"^unknown planner setting\(s\): mppi.mppi_samples \(known in mppi: "):
        PlannerConfig.from_dict({"mppi": {"mppi_samples": 3}})
    with pytest.raises(RopePlanningError, match=r"^planner setting trial must be a mapping of settings, got 3$"):
        PlannerConfig.from_dict({"trial": 3})
    with pytest.raises(RopePlanningError, match=r"^mppi.samples must be >= 1, got 0$"):
        PlannerConfig.from_dict({"mppi": {"samples": 0}})


def test_the_flat_names_are_one_table_derived_from_the_fields():
    assert sorted(FLAT_NAMES.values()) == sorted(leaf_paths(PlannerConfig))  # one flat name per setting
    assert len(leaf_paths(PlannerConfig)) == 28
    assert {k: v for k, v in FLAT_NAMES.items() if k != v.split(".")[1]} == RENAMED
    assert FLAT_NAMES["mppi_lambda"] == "mppi.temperature" and FLAT_NAMES["goal_bias"] == "search.goal_bias"
    assert nest_flat({"mppi_lambda": 0.1, "goal_bias": 0.2, "nope": 1}) == \
        {"search": {"goal_bias": 0.2}, "mppi": {"temperature": 0.1}, "nope": 1}
    with pytest.raises(RopePlanningError, match=r"^unknown planner setting\(s\): search \(in a flat config "):
        PlannerConfig.from_flat_dict({"search": {}})  # the old-format reader takes flat names only
    assert CLOCK_KINDS == ("robot", "wall", "extensions") and make_clock("extensions").kind == "extensions"


def test_set_takes_dotted_keys_and_flat_names_alike():
    dotted = load_planner_config(overrides=["search.goal_bias=0.1", "mppi.samples=64", "trial.budget_kind=wall"])
    flat = load_planner_config(overrides=["goal_bias=0.1", "mppi_samples=64", "budget_kind=wall"])
    assert dotted == flat == PlannerConfig(goal_bias=0.1, mppi_samples=64, budget_kind="wall")
    with pytest.raises(RopePlanningError, match=r"^unknown planner setting\(s\): search.mppi_samples "):
        load_planner_config(overrides=["search.mppi_samples=1"])


def test_a_flat_config_file_reads_as_the_nested_one(tmp_path):
    (tmp_path / "flat.yaml").write_text("goal_bias: 0.2\nrecovery_samples: 8\nmppi_lambda: 0.1\n")
    (tmp_path / "nested.yaml").write_text("search:\n  goal_bias: 0.2\nrecovery:\n  samples: 8\nmppi:\n"
                                          "  temperature: 0.1\n")
    assert load_planner_config(tmp_path / "flat.yaml") == load_planner_config(tmp_path / "nested.yaml") == \
        PlannerConfig(goal_bias=0.2, recovery_samples=8, mppi_lambda=0.1)


def test_named_presets_load_like_the_model_presets(tmp_path, capsys):
    assert planner_preset_names() == ["default", "quick"]
    assert load_planner_config(preset="default") == PlannerConfig()  # the file spells out every default
    quick = load_planner_config(preset="quick")
    assert quick == PlannerConfig(budget_kind="extensions", attempt_extensions=2000, trial_extensions=6000)
    args = argparse.Namespace(preset="quick", config=None, overrides=["goal_bias=0.1"], budget_clock=None)
    assert resolve_planner_config(args) == quick.replace(goal_bias=0.1)  # --set goes over the preset
    with pytest.raises(RopePlanningError, match=r"^unknown planner preset 'fast' \(presets: default, quick\)$"):
        load_planner_config(preset="fast")
    assert main(["plan", "--preset", "fast", "--scene", str(tmp_path / "none.json")]) == 1  # a usage error
    assert "error: argument --preset: invalid choice: 'fast'" in capsys.readouterr().err


def _asked(header, planner_config):
    asked = {k: header[k] for k in FIXED_SETTINGS if k not in ("format", "package_version")}
    return asked | {"methods": header["methods"], "n_scenes": header["n_scenes"],
                    "trial_config": {**header["trial_config"], "planner_config": planner_config}}


def test_a_run_header_written_before_resumes_with_the_same_command(tmp_path):
    """docs/results/full/dragging/run.json (format 3, the planner config flat; a benchmark run with the
    default settings) is what the same command resolves to now: merge_header reads it as format 4,
    the same settings nested, and refuses another setting by its nested name."""
    header = json.loads(RUN.read_text())
    assert header["format"] == 3 and "mppi_samples" in header["trial_config"]["planner_config"]
    config = resolve_planner_config(argparse.Namespace(config=None, overrides=[], budget_clock=None))
    assert PlannerConfig.from_flat_dict(header["trial_config"]["planner_config"]) == config
    (tmp_path / RUN_MANIFEST).write_text(RUN.read_text())
    merged = merge_header(tmp_path, _asked(header, config.to_dict()), ("trials.jsonl",))
    assert merged["format"] == RUN_FORMAT == 4 and merged["trial_config"]["planner_config"] == config.to_dict()
    assert list(merged["trial_config"]["planner_config"]) == ["search", "gate", "recovery", "trial", "mppi"]
    assert (tmp_path / RUN_MANIFEST).read_text() == RUN.read_text()  # merge_header only reads
    with pytest.raises(RopePlanningError, match=r"planner_config.mppi.temperature is 0.05 there, 0.1 now"):
        merge_header(tmp_path, _asked(header, config.replace(mppi_lambda=0.1).to_dict()), ("trials.jsonl",))


def test_the_nested_example_of_docs_planning_md_loads(tmp_path):
    doc = (Path(__file__).resolve().parents[1] / "docs" / "planning.md").read_text()
    section = doc.split("## Planner settings on the command line", 1)[1]
    example = section.split("```yaml\n", 1)[1].split("```", 1)[0]
    (tmp_path / "planner.yaml").write_text(example)
    assert load_planner_config(tmp_path / "planner.yaml") == PlannerConfig()  # the example shows the defaults
    assert all(f"| `{flat}` | `{path}` |" in section for flat, path in RENAMED.items())  # the alias table
