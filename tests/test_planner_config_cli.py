"""Planner settings on the command line (`--config FILE`, `--set KEY=VALUE`, `--budget-clock`): they
reach every trial, the run header stores them, a resume with others is refused, `report` prints them;
under `--budget-clock extensions` the same seed gives the same files, byte for byte."""

import json

import pytest

from rope_planning.benchmark import trial_functions
from rope_planning.benchmark.suites import make_suite
from rope_planning.cli import plan_cmd
from rope_planning.cli.main import main
from rope_planning.planning import PlannerConfig, TrialSpec, load_planner_config
from rope_planning.planning.config import FLAT_NAMES
from rope_planning.planning.kinematic_models import kinematic_models
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task

FAST = ["--budget-clock", "extensions", "--set", "attempt_extensions=300", "trial_extensions=900"]


@pytest.fixture()
def kinematic(monkeypatch):
    """`plan` and benchmark workers (in-process: --workers 1) use kinematic models, not trained ones."""
    monkeypatch.setattr(plan_cmd, "load_models", lambda task, directory: kinematic_models(task))
    monkeypatch.setattr(trial_functions, "_models", lambda name, models_dir: kinematic_models(make_task(name)))


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("scenes") / "dragging.json"
    generate_scene(make_task("dragging"), "cluttered", 1).save(path)
    return path


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    return make_suite("dragging", tmp_path_factory.mktemp("suite") / "s", n_scenes=2).path


def _error(capsys, argv):
    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_config_file_then_overrides(tmp_path):
    yaml_file = tmp_path / "p.yaml"
    yaml_file.write_text("goal_bias: 0.2\nplanner: KPIECE1\nensemble_threshold: 0.001\n")
    config = load_planner_config(yaml_file, ["goal_bias=0.1", "attempt_time_s=3e1"])
    assert (config.search.goal_bias, config.search.planner, config.gate.ensemble_threshold,
            config.trial.attempt_time_s) == \
        (0.1, "KPIECE1", 0.001, 30.0)
    json_file = tmp_path / "p.json"
    json_file.write_text(json.dumps({"max_replans": 7, "budget_kind": "time"}))
    assert load_planner_config(json_file).trial.max_replans == 7
    assert load_planner_config(json_file).trial.budget_kind == "wall"  # the older name of the wall clock
    assert load_planner_config() == PlannerConfig()


@pytest.mark.parametrize("argv, message", [
    (["--set", "goal_bais=0.1"], "unknown planner setting(s): goal_bais"),
    (["--set", "goal_bias=nan"], "goal_bias must be a finite number, got 'nan'"),
    (["--set", "attempt_time_s=.inf"], "attempt_time_s must be a finite number"),
    (["--set", "max_replans=2.5"], "max_replans must be int, got 2.5"),
    (["--set", "planner=[1]"], "planner must be str"),
    (["--set", "goal_bias"], "is not key=value"),
    (["--set", "goal_bias=[0.1"], "not valid YAML"),
    (["--set", "attempt_time_s=-1"], "attempt_time_s must be > 0"),
    (["--budget-clock", "wall", "--set", "budget_kind=robot"], "disagree"),
])
def test_bad_settings_are_one_line(kinematic, scene_file, capsys, argv, message):
    assert message in _error(capsys, ["plan", "--scene", str(scene_file), *argv])


def test_bad_config_files_are_one_line(kinematic, scene_file, tmp_path, capsys):
    for name, text, message in [("a.yaml", "goal_bias: [0.1\n", "not valid YAML or JSON"),
                                ("b.yaml", "- 1\n- 2\n", "expected a mapping"),
                                ("c.json", '{"rope_weight": "heavy"}', "rope_weight must be a finite number"),
                                ("d.yaml", "tree_edges: 5\n", "unknown planner setting(s): tree_edges")]:
        (tmp_path / name).write_text(text)
        assert message in _error(capsys, ["plan", "--scene", str(scene_file), "--config", str(tmp_path / name)])


def test_plan_record_is_byte_for_byte_the_same_under_an_extension_budget(kinematic, scene_file, tmp_path, capsys):
    files = [tmp_path / "a.json", tmp_path / "b.json"]
    for f in files:
        assert main(["plan", "--scene", str(scene_file), "--seed", "3", "--record", str(f), "--quiet", *FAST]) == 0
    assert files[0].read_bytes() == files[1].read_bytes()
    record = json.loads(files[0].read_text())
    assert record["budget_clock"] == "extensions" and record["time_spent"] is None
    assert record["record_format"] == 3 and record["config"]["trial"]["attempt_extensions"] == 300
    assert record["extensions_used"] <= 900 + 300
    assert "extensions" in capsys.readouterr().out


def test_plan_uses_the_config_file_and_overrides(kinematic, scene_file, tmp_path):
    (tmp_path / "p.yaml").write_text("search:\n  goal_bias: 0.2\nrecovery:\n  samples: 8\n")
    out = tmp_path / "r.json"
    assert main(["plan", "--scene", str(scene_file), "--config", str(tmp_path / "p.yaml"), "--planner", "EST",
                 "--record", str(out), "--quiet", *FAST, "goal_bias=0.3"]) == 0
    config = json.loads(out.read_text())["config"]
    assert (config["search"]["goal_bias"], config["recovery"]["samples"], config["search"]["planner"],
            config["trial"]["budget_kind"]) == \
        (0.3, 8, "EST", "extensions")


def _bench(suite, out, *extra):
    return main(["benchmark", "--suite", str(suite), "--methods", "no-classifier,classifier", "--models",
                 str(out.parent / "M"), "--out", str(out), "--quiet", *FAST, *extra])


def test_benchmark_carries_the_config_to_every_trial_and_the_header(kinematic, suite, tmp_path, capsys):
    (tmp_path / "M").mkdir()  # an (empty) models folder: the header records its checksums
    out = tmp_path / "run"
    assert _bench(suite, out, "goal_bias=0.1") == 0
    header = json.loads((out / "run.json").read_text())
    resolved = header["trial_config"]["planner_config"]
    assert header["format"] == 4 and header["budget_clock"] == "extensions"
    assert resolved["search"]["goal_bias"] == 0.1
    assert resolved == load_planner_config(overrides=["budget_kind=extensions", "attempt_extensions=300",
                                                      "trial_extensions=900", "goal_bias=0.1"]).to_dict()
    lines = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
    assert len(lines) == 4 and all(e["record"]["config"] == resolved for e in lines)  # what the workers used
    capsys.readouterr()
    # a resume with another setting is refused, naming it; the trials are kept
    message = _error(capsys, ["benchmark", "--suite", str(suite), "--methods", "no-classifier", "--models",
                              str(tmp_path / "M"), "--out", str(out), "--quiet", *FAST, "goal_bias=0.2"])
    assert "trial_config.planner_config.search.goal_bias is 0.1 there, 0.2 now" in message
    assert len((out / "trials.jsonl").read_text().splitlines()) == 4
    assert main(["report", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "budget clock: extensions" in printed and "goal_bias=0.1" in printed and "trial_extensions=900" in printed


def test_two_benchmark_runs_write_the_same_trials_file(kinematic, suite, tmp_path):
    (tmp_path / "M").mkdir()
    assert _bench(suite, tmp_path / "a") == 0
    assert _bench(suite, tmp_path / "b") == 0
    first = (tmp_path / "a" / "trials.jsonl").read_bytes()
    assert first == (tmp_path / "b" / "trials.jsonl").read_bytes()
    assert b'"wall_s"' not in first and b'"worker"' not in first


def test_config_options_are_for_the_planner_trial_only(suite, tmp_path, capsys):
    message = _error(capsys, ["benchmark", "--suite", str(suite), "--methods", "a", "--trial", "synthetic",
                              "--budget", "0.01", "--out", str(tmp_path / "s"), "--set", "goal_bias=0.1"])
    assert "apply to --trial planner only" in message


def _flat(nested):
    """The flat form older files stored (run header format 3, record format 2)."""
    flat_name = {path: name for name, path in FLAT_NAMES.items()}
    return {flat_name[f"{part}.{k}"]: v for part, settings in nested.items() for k, v in settings.items()}


def test_a_folder_in_the_flat_form_resumes_and_reads_back(kinematic, suite, tmp_path, capsys):
    """A run folder as the code before the nested config wrote it (format-3 header, format-2 records, the
    planner config flat) resumes with the same command: new trials are appended in the nested form,
    the old lines stay as they were, and every line reads back as the spec it ran."""
    (tmp_path / "M").mkdir()
    out = tmp_path / "run"
    assert _bench(suite, out, "goal_bias=0.1") == 0
    header = json.loads((out / "run.json").read_text())
    header["format"] = 3
    header["trial_config"]["planner_config"] = _flat(header["trial_config"]["planner_config"])
    (out / "run.json").write_text(json.dumps(header, indent=1) + "\n")
    lines = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()][:2]  # scene_000 only
    for entry in lines:
        entry["record"] |= {"record_format": 2, "config": _flat(entry["record"]["config"])}
    old_text = "".join(json.dumps(e) + "\n" for e in lines)
    (out / "trials.jsonl").write_text(old_text)
    assert _bench(suite, out, "goal_bias=0.1") == 0  # the same command: resumes, runs scene_001's trials
    text = (out / "trials.jsonl").read_text()
    assert text.startswith(old_text) and len(text.splitlines()) == 4
    merged = json.loads((out / "run.json").read_text())
    assert merged["format"] == 4 and merged["trial_config"]["planner_config"]["search"]["goal_bias"] == 0.1
    for entry in map(json.loads, text.splitlines()):
        spec = TrialSpec.from_run_header(merged, entry["method"], entry["seed"])
        assert spec == TrialSpec.from_record(entry["record"]) and spec.config.search.goal_bias == 0.1
    assert [json.loads(t)["record"]["record_format"] for t in text.splitlines()] == [2, 2, 3, 3]
    assert main(["report", str(out)]) == 0 and "search.goal_bias=0.1" in capsys.readouterr().out
