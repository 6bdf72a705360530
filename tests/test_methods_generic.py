"""Every registered planning method, generically (as test_tasks_generic.py does for tasks): it builds
from the kinematic stand-in models, plans a toy problem to a well-formed plan, and runs a trial in
MuJoCo whose record is valid and survives JSON. A new method is covered by registering it."""

import json

import numpy as np
import pytest

from rope_planning.planning import PlannerConfig, TrialRecord, TrialSpec, method_names
from rope_planning.planning.kinematic_models import kinematic_models
from rope_planning.planning.methods import MethodContext, make_method
from rope_planning.planning.plan_result import PLAN_STATUSES, rollout_plan
from rope_planning.planning.trial import STOP_REASONS, run_trial
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task

# An extension budget keeps outcomes independent of machine load; the small MPPI keeps it fast.
TOY = PlannerConfig(budget_kind="extensions", attempt_extensions=1500, trial_extensions=3000, max_replans=2,
                    mppi_samples=32, mppi_horizon=4, mppi_iterations=1)


@pytest.fixture(scope="module")
def problem():
    # A limp rope: the follow-the-leader stand-in dynamics models one (as in test_planning_trial.py).
    task = make_task("dragging", sim={"bend_stiffness": 0.0})
    return task, generate_scene(task, "free", 2)


@pytest.mark.parametrize("name", method_names())
def test_method_builds_and_plans_a_toy_problem(problem, name):
    task, scene = problem
    models = kinematic_models(task)
    method = make_method(name)
    assert method.name == name and method.summary
    ctx = MethodContext(task, scene, models, TOY, scene.collision_world(), np.random.default_rng(0))
    planner, recovery = method.build(ctx)
    assert (recovery is not None) == (method.recovery is not None)
    result = planner.plan(scene.start, time_limit=np.inf, seed=0, max_extensions=500)
    assert result.status in PLAN_STATUSES
    k = len(result.actions)
    assert result.actions.shape == (k, task.action_dim)
    assert result.planned_states.shape == (k + 1, task.state_dim)
    np.testing.assert_allclose(result.planned_states[0], scene.start)
    assert np.all(np.linalg.norm(result.actions, axis=1) <= task.options.max_step + 1e-9)
    if k and name != "mppi":  # the tree's states are the planned dynamics' rollout of its actions
        dynamics = getattr(models, method.dynamics)
        np.testing.assert_allclose(rollout_plan(dynamics, scene.start, result.actions, scene.obstacles),
                                   result.planned_states, atol=1e-6)
    assert 0 <= result.stats["extensions"] <= 500


@pytest.mark.parametrize("name", method_names())
def test_method_trial_gives_a_valid_record(problem, name):
    task, scene = problem
    record = run_trial(task, scene, TrialSpec(name, seed=1, config=TOY), kinematic_models(task))
    assert record.method == name and record.task == task.name and record.seed == 1
    assert record.stop_reason in STOP_REASONS
    assert record.success == (record.final_distance <= task.goal_tolerance)
    assert record.goal_tolerance == task.goal_tolerance
    assert 1 <= record.n_attempts <= TOY.trial.max_replans + 1
    assert record.extensions_used <= TOY.trial.trial_extensions
    actions = np.asarray(record.executed_actions, dtype=float).reshape(-1, task.action_dim)
    assert np.all(np.linalg.norm(actions, axis=1) <= task.options.max_step + 1e-9)
    assert record.initial_distance == pytest.approx(task.goal_distance(scene.start, scene.goal), abs=0.02)
    if make_method(name).recovery is None:
        assert record.n_recoveries == 0
    again = TrialRecord.from_dict(json.loads(json.dumps(record.to_dict())))
    assert again == record
