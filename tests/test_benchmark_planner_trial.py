"""The default trial function hands the right scene, method, budget and seed to the planner."""

from pathlib import Path

import pytest

import rope_planning.planning as planning
from rope_planning.benchmark import trial_functions
from rope_planning.benchmark.runner import run_benchmark
from rope_planning.benchmark.suites import load_suite
from rope_planning.benchmark.trial_functions import PlannerTrial
from rope_planning.cli.main import main
from rope_planning.models import default_models_dir

REPO = Path(__file__).resolve().parents[1]
QUICK = REPO / "data/suites/dragging_quick"


class _Record:
    def __init__(self, **fields):
        self.fields = fields

    def to_dict(self):
        return self.fields


def test_planner_trial_calls_run_trial(monkeypatch, tmp_path):
    calls = []

    def fake_run_trial(task, scene, spec, models, scene_file):
        assert spec.config == planning.PlannerConfig()  # no config given: the defaults
        calls.append((task.name, scene.seed, spec.method, models, spec.budget_s, spec.seed, Path(scene_file).name))
        return _Record(method=spec.method, final_distance=0.01 * len(calls), time_spent=1.5, attempts=[{}, {}],
                       recoveries=[{}], n_attempts=2, n_recoveries=1)

    monkeypatch.setattr(planning, "run_trial", fake_run_trial)
    monkeypatch.setattr(trial_functions, "_models", lambda task, models_dir: f"models:{task}:{models_dir}")
    (tmp_path / "M").mkdir()  # an (empty) models folder: the run header records its checksums
    summary = run_benchmark(load_suite(QUICK), ["classifier"], tmp_path / "run", PlannerTrial(str(tmp_path / "M")),
                            "planner",
                            budget_s=7.0, seed=3, max_scenes=2, progress=False)
    assert (summary.finished, summary.errors) == (2, 0)
    calls = [c[:3] + ("models:dragging:M" if c[3] == f"models:dragging:{tmp_path / 'M'}" else c[3],) + c[4:]
             for c in calls]
    assert [c[:4] + (c[4], c[6]) for c in calls] == [
        ("dragging", 1_000_000, "classifier", "models:dragging:M", 7.0, "scene_000.json"),
        ("dragging", 1_000_001, "classifier", "models:dragging:M", 7.0, "scene_001.json"),
    ]
    assert calls[0][5] != calls[1][5]  # each scene its own seed


def test_unknown_method_is_refused_before_running(tmp_path, capsys):
    code = main(["benchmark", "--task", "dragging", "--suite", str(QUICK), "--methods", "classifier,magic",
                 "--out", str(tmp_path / "run")])
    assert code == 1
    assert "unknown method(s) magic" in capsys.readouterr().err
    assert not (tmp_path / "run" / "trials.jsonl").exists()


@pytest.mark.slow
@pytest.mark.skipif(not (default_models_dir("dragging")).is_dir(), reason="no shipped dragging models in data/")
def test_real_planner_on_one_quick_scene(tmp_path):
    out = tmp_path / "run"
    assert main(["benchmark", "--task", "dragging", "--suite", str(QUICK), "--methods", "classifier+recovery",
                 "--budget", "20", "--max-scenes", "1", "--out", str(out), "--quiet"]) == 0
    assert main(["report", str(out)]) == 0
