"""run_trial end to end in MuJoCo with kinematic models: success, recovery when stuck, budget, records."""

import json
import time

import numpy as np
import pytest

from rope_planning.errors import RopePlanningError
from rope_planning.planning import PlannerConfig, TrialRecord, TrialTrace, method_names, run_trial
from rope_planning.planning.kinematic_models import ConstantClassifier, FollowTheLeaderDynamics, kinematic_models
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task


@pytest.fixture(scope="module")
def dragging():
    task = make_task("dragging")
    return task, generate_scene(task, "cluttered", 1)


def test_gated_trial_succeeds_in_simulation(dragging):
    task, scene = dragging
    trace = TrialTrace()
    record = run_trial(task, scene, "classifier+recovery", kinematic_models(task), budget_s=60, seed=0, trace=trace)
    assert record.success and record.stop_reason == "success"
    assert record.final_distance <= task.goal_tolerance < record.initial_distance
    assert record.n_attempts >= 1 and record.attempts[0].status in ("exact", "approximate")
    assert len(trace.executed_states) == len(record.executed_actions) + 1
    assert task.goal_distance(trace.executed_states[-1], scene.goal) == pytest.approx(record.final_distance)
    json.dumps(record.to_dict())


def test_record_round_trips_through_json(dragging):
    task, scene = dragging
    record = run_trial(task, scene, "no-classifier", kinematic_models(task), budget_s=30, seed=3)
    again = TrialRecord.from_dict(json.loads(json.dumps(record.to_dict())))
    assert again == record


def test_recovery_is_invoked_when_stuck(dragging):
    task, scene = dragging
    models = kinematic_models(task, p_reliable=0.0)
    config = PlannerConfig(max_replans=4)
    record = run_trial(task, scene, "classifier+recovery", models, budget_s=30, config=config)
    assert record.stop_reason == "max_replans"
    assert [a.status for a in record.attempts] == ["not_progressing"] * 4
    assert record.n_recoveries == 4 and len(record.executed_actions) == 4
    assert models.recovery.calls == 4
    norms = np.linalg.norm(np.asarray(record.executed_actions), axis=1)
    assert np.all(norms > 0.5 * task.options["max_step"])  # the scored recovery prefers long actions


def test_random_recovery_and_giving_up_without_recovery(dragging):
    task, scene = dragging
    models = kinematic_models(task, p_reliable=0.0)
    rec = run_trial(task, scene, "classifier+random-recovery", models, budget_s=30,
                    config=PlannerConfig(max_replans=3))
    assert rec.n_recoveries == 3 and all(r.predicted_probability is None for r in rec.recoveries)
    stuck = run_trial(task, scene, "classifier", models, budget_s=30, config=PlannerConfig(max_stuck_replans=2))
    assert stuck.stop_reason == "stuck" and stuck.n_recoveries == 0 and not stuck.executed_actions


def test_budget_is_respected(dragging):
    task, scene = dragging
    models = kinematic_models(task)
    models.classifier = ConstantClassifier(task.name, 0.9)
    config = PlannerConfig(attempt_time_s=1.0)
    unreachable = scene.__class__(**{**scene.__dict__, "goal": np.array([-0.7, 0.75, task.rope.radius])})
    t0 = time.perf_counter()
    record = run_trial(task, unreachable, "classifier", models, budget_s=3.0, config=config)
    wall = time.perf_counter() - t0
    assert record.stop_reason == "budget" and not record.success
    assert record.time_spent <= 3.0 + 1.0 and wall <= 3.0 + 2.0
    assert record.n_attempts >= 2


@pytest.mark.parametrize("method", ["collision-checking", "ensemble-gating", "full-dynamics", "mppi"])
def test_other_methods_run(method):
    task = make_task("dragging")
    scene = generate_scene(task, "free", 2)
    record = run_trial(task, scene, method, kinematic_models(task), budget_s=5, seed=1,
                       config=PlannerConfig(mppi_samples=64, mppi_horizon=6, mppi_iterations=1))
    assert record.n_attempts >= 1 and record.executed_actions
    assert record.final_distance < record.initial_distance


def test_attempts_leave_budget_for_execution():
    from rope_planning.planning.trial import attempt_limit

    config = PlannerConfig(attempt_time_s=60.0, execution_reserve_s=2.0)
    assert attempt_limit(config, 180.0) == 60.0
    assert attempt_limit(config, 40.0) == 38.0
    assert attempt_limit(config, 3.0) == 1.5


def test_method_registry():
    assert method_names()[:2] == ["classifier+recovery", "classifier"]
    assert {"no-classifier", "full-dynamics", "ensemble-gating", "collision-checking", "mppi",
            "classifier+random-recovery"} <= set(method_names())


def test_bad_input_is_refused_before_planning(dragging):
    task, scene = dragging
    models = kinematic_models(task)
    with pytest.raises(RopePlanningError, match="unknown method"):
        run_trial(task, scene, "nope", models)
    with pytest.raises(RopePlanningError, match="trained for task 'dual'"):
        other = kinematic_models(task)
        other.classifier = ConstantClassifier("dual")
        run_trial(task, scene, "classifier", other)
    with pytest.raises(RopePlanningError, match="needs a recovery model"):
        run_trial(task, scene, "classifier+recovery", kinematic_models(task).__class__(FollowTheLeaderDynamics(task),
                                                                                      ConstantClassifier(task.name)))
    far = scene.__class__(**{**scene.__dict__, "goal": np.array([5.0, 0.0, task.rope.radius])})
    with pytest.raises(RopePlanningError, match="out of bounds"):
        run_trial(task, far, "no-classifier", models)
    ob = scene.obstacles[0]
    blocked = scene.__class__(**{**scene.__dict__, "goal": np.array([ob.pos[0], ob.pos[1], task.rope.radius])})
    with pytest.raises(RopePlanningError, match="inside an obstacle"):
        run_trial(task, blocked, "no-classifier", models)
    start = scene.start.copy()
    start[:2] = ob.pos[:2]
    with pytest.raises(RopePlanningError, match="start state in collision"):
        run_trial(task, scene.__class__(**{**scene.__dict__, "start": start}), "no-classifier", models)


@pytest.mark.slow
def test_shipped_models_solve_the_demo_dragging_scene():
    from rope_planning.cli.demo_cmd import demo_scene_path
    from rope_planning.models import default_models_dir, load_model_bundle
    from rope_planning.scenes import Scene

    directory = default_models_dir("dragging")
    if not directory.is_dir():
        pytest.skip(f"no shipped models in {directory}")
    scene = Scene.load(demo_scene_path("dragging"))
    task = scene.make_task()
    record = run_trial(task, scene, "classifier+recovery", load_model_bundle(directory, task), budget_s=60, seed=0)
    assert record.success, record.to_dict()
