"""The gated OMPL planner on kinematic rope models: it solves, it rejects, it batches."""

import numpy as np
import pytest

from rope_planning.planning import PlannerConfig
from rope_planning.planning.kinematic_models import ConstantClassifier, FollowTheLeaderDynamics
from rope_planning.planning.ompl_planner import OmplPlanner
from rope_planning.planning.plan_result import rollout
from rope_planning.planning.transition_gates import AcceptAll, ClassifierGate, CollisionGate, EnsembleGate
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task


@pytest.fixture(scope="module")
def dragging():
    task = make_task("dragging")
    return task, generate_scene(task, "cluttered", 1)


@pytest.mark.parametrize("planner", ["RRT", "KPIECE1", "EST"])
def test_planner_reaches_goal_in_prediction(dragging, planner):
    task, scene = dragging
    dyn = FollowTheLeaderDynamics(task)
    ompl = OmplPlanner(task, scene.obstacles, scene.goal, dyn, AcceptAll(), PlannerConfig(planner=planner))
    result = ompl.plan(scene.start, time_limit=10.0, seed=1)
    assert result.status == "exact", result
    assert result.predicted_distance <= task.goal_tolerance
    assert len(result.actions) >= 1 and result.tree_size > len(result.actions)
    # the plan's predicted states are what the dynamics give for its actions, from the start
    np.testing.assert_allclose(result.planned_states, rollout(dyn, scene.start, result.actions), atol=1e-9)
    norms = np.linalg.norm(result.actions, axis=1)
    assert np.all(norms <= task.options["max_step"] + 1e-9)
    assert result.tree_edges is not None and result.tree_edges.shape[1:] == (2, 3)


def test_sst_refused_with_one_line(dragging):
    from rope_planning.errors import RopePlanningError

    task, scene = dragging
    planner = OmplPlanner(task, scene.obstacles, scene.goal, FollowTheLeaderDynamics(task), AcceptAll(),
                          PlannerConfig(planner="SST"))
    with pytest.raises(RopePlanningError, match="SST"):
        planner.plan(scene.start, 1.0)


def test_planned_gripper_moves_are_collision_free(dragging):
    from rope_planning.sim.action_sampling import action_valid

    task, scene = dragging
    dyn = FollowTheLeaderDynamics(task)
    result = OmplPlanner(task, scene.obstacles, scene.goal, dyn, AcceptAll(), PlannerConfig()).plan(scene.start, 10.0)
    world = scene.collision_world()
    for s, a in zip(result.planned_states[:-1], result.actions):
        assert action_valid(task, s, a, world)


def test_always_reject_classifier_reports_not_progressing(dragging):
    task, scene = dragging
    clf = ConstantClassifier(task.name, p=0.5)  # p <= threshold is a rejection
    config = PlannerConfig(max_consecutive_rejections=12)
    ompl = OmplPlanner(task, scene.obstacles, scene.goal, FollowTheLeaderDynamics(task),
                       ClassifierGate(clf, scene.obstacles, 0.5), config)
    result = ompl.plan(scene.start, time_limit=10.0)
    assert result.status == "not_progressing"
    assert result.planning_time < 5.0
    assert result.tree_size == 1  # no rejected edge entered the tree
    assert result.stats["rejected"] == 12 and result.stats["accepted"] == 0
    assert clf.calls == 12


def test_collision_gate_rejects_penetrating_predictions():
    task = make_task("dragging")
    scene = generate_scene(task, "cluttered", 1)
    gate = CollisionGate(task, scene.obstacles)
    ob = scene.obstacles[0]
    inside = scene.start.copy()
    inside[3:6] = [ob.pos[0], ob.pos[1], task.rope.radius]
    ok = gate.accept(np.stack([scene.start, scene.start]), np.zeros((2, 2)), np.stack([scene.start, inside]), None)
    assert ok.tolist() == [True, False]


def test_ensemble_gate_rejects_disagreement_above_threshold():
    gate = EnsembleGate(threshold=1e-3)
    x = np.zeros((3, 33))
    assert gate.accept(x, np.zeros((3, 2)), x, np.array([0.0, 1e-3, 2e-3])).tolist() == [True, True, False]
    with pytest.raises(ValueError):
        gate.accept(x, np.zeros((3, 2)), x, None)


@pytest.mark.parametrize("k", [1, 4])
def test_candidates_per_extension_share_one_model_call(dragging, k):
    task, scene = dragging
    dyn = FollowTheLeaderDynamics(task)
    ompl = OmplPlanner(task, scene.obstacles, scene.goal, dyn, AcceptAll(), PlannerConfig(candidates_per_extension=k))
    result = ompl.plan(scene.start, time_limit=10.0, seed=2)
    assert result.status == "exact"
    st = result.stats
    model_calls_in_search = dyn.calls - len(result.actions)  # rollout of the plan: one call per action
    assert model_calls_in_search <= st["extensions"]
    assert st["candidates"] <= k * model_calls_in_search
    if k > 1:
        assert st["candidates"] > model_calls_in_search


def test_dual_arm_plan_respects_gripper_distance():
    task = make_task("dual")
    scene = generate_scene(task, "cluttered", 0)
    dyn = FollowTheLeaderDynamics(task)
    result = OmplPlanner(task, scene.obstacles, scene.goal, dyn, AcceptAll(), PlannerConfig()).plan(scene.start, 10.0)
    assert result.status == "exact"
    gaps = np.linalg.norm(np.diff(task.grippers(result.planned_states), axis=1)[:, 0], axis=-1)
    assert np.all(gaps <= task.options["max_gripper_distance"] + 1e-9)
