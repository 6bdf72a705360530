"""Each check of a trial runs once per command: `plan` checks the scene before loading the models and the
models after, then runs the trial without checking again; `run_trial` called directly checks both itself."""

import pytest

from rope_planning.cli import plan_cmd
from rope_planning.cli.main import main
from rope_planning.errors import RopePlanningError
from rope_planning.planning import PlannerConfig, TrialSpec, run_trial
from rope_planning.planning import trial as trial_module
from rope_planning.planning.kinematic_models import ConstantClassifier, kinematic_models
from rope_planning.planning.methods import Method
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task

COUNTED = PlannerConfig(budget_kind="extensions", attempt_extensions=2000, trial_extensions=4000, max_replans=1)


@pytest.fixture()
def calls(monkeypatch):
    """Counts of `check_problem` (wherever it is called from) and `Method.check_models` calls."""
    counts = {"check_problem": 0, "check_models": 0}
    check_problem, check_models = trial_module.check_problem, Method.check_models

    def problem_spy(task, scene):
        counts["check_problem"] += 1
        return check_problem(task, scene)

    def models_spy(self, models, task):
        counts["check_models"] += 1
        return check_models(self, models, task)

    monkeypatch.setattr(trial_module, "check_problem", problem_spy)
    monkeypatch.setattr(plan_cmd, "check_problem", problem_spy)
    monkeypatch.setattr(Method, "check_models", models_spy)
    return counts


def test_plan_checks_the_problem_and_the_models_once(monkeypatch, tmp_path, calls, capsys):
    monkeypatch.setattr(plan_cmd, "load_models", lambda task, directory: kinematic_models(task))
    monkeypatch.setattr(plan_cmd, "planner_config", lambda args: COUNTED)
    scene = tmp_path / "scene.json"
    generate_scene(make_task("dragging"), "free", 2).save(scene)
    record = tmp_path / "record.json"
    assert main(["plan", "--scene", str(scene), "--method", "classifier", "--quiet", "--record", str(record)]) == 0
    assert record.is_file() and "dragging / classifier:" in capsys.readouterr().out
    assert calls == {"check_problem": 1, "check_models": 1}


def test_run_trial_alone_checks_once_and_refuses_bad_models(calls):
    task = make_task("dragging", sim={"bend_stiffness": 0.0})
    scene = generate_scene(task, "free", 2)
    run_trial(task, scene, TrialSpec("classifier", seed=0, config=COUNTED), kinematic_models(task))
    assert calls == {"check_problem": 1, "check_models": 1}
    other = kinematic_models(task)
    other.classifier = ConstantClassifier("dual")
    with pytest.raises(RopePlanningError, match="^the classifier model was trained for task 'dual', not 'dragging'$"):
        run_trial(task, scene, TrialSpec("classifier", config=COUNTED), other)
    assert calls == {"check_problem": 2, "check_models": 2}
