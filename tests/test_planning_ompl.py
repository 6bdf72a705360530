"""The gated OMPL planner on kinematic rope models: it solves, it rejects, it batches, and a seed fixes
its plan. Every plan here is bounded by a count of extensions (`max_extensions`), never by the clock,
so machine load cannot change a result; the clock-bounded mode is tested on a fake clock."""

import math

import numpy as np
import pytest

from rope_planning.planning import PlannerConfig, SearchConfig
from rope_planning.planning import ompl_planner as ompl_module
from rope_planning.planning.clearance_map import ClearanceMap
from rope_planning.planning.kinematic_models import ConstantClassifier, FollowTheLeaderDynamics
from rope_planning.planning.ompl_planner import OmplPlanner
from rope_planning.planning.plan_result import rollout_plan
from rope_planning.planning.transition_gates import AcceptAll, ClassifierGate, CollisionGate, EnsembleGate
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task
from fake_clock import FakeClock

BUDGET = 20_000  # extensions; the plans below need 90-6,000 (KPIECE1 the most)


@pytest.fixture(scope="module")
def dragging():
    task = make_task("dragging")
    return task, generate_scene(task, "cluttered", 1)


_CLEARANCE = {}  # one clearance map per scene (built in seconds, read-only once built)


def _planner(task, scene, config=None, goal=None):
    config = config or PlannerConfig()
    key = (task.name, scene.seed, scene.kind)
    if key not in _CLEARANCE:
        _CLEARANCE[key] = ClearanceMap(task, scene.obstacles, config.search.clearance_resolution)
    return OmplPlanner(task, scene.obstacles, scene.goal if goal is None else goal, FollowTheLeaderDynamics(task),
                       AcceptAll(), config.search, clearance=_CLEARANCE[key])


def _unreachable(task):
    return np.array([-0.7, 0.75, task.rope.radius])  # behind the workspace corner: never within tolerance


@pytest.mark.parametrize("planner", ["RRT", "KPIECE1", "EST"])
def test_planner_reaches_goal_in_prediction(dragging, planner):
    task, scene = dragging
    ompl = _planner(task, scene, PlannerConfig(planner=planner))
    result = ompl.plan(scene.start, math.inf, seed=1, max_extensions=BUDGET)
    assert result.status == "exact", result
    assert result.stats["extensions"] < BUDGET
    assert result.predicted_distance <= task.goal_tolerance
    assert len(result.actions) >= 1 and result.tree_size > len(result.actions)
    # the plan's predicted states are what the dynamics give for its actions, from the start
    np.testing.assert_allclose(result.planned_states, rollout_plan(ompl.dynamics, scene.start, result.actions),
                               atol=1e-9)
    norms = np.linalg.norm(result.actions, axis=1)
    assert np.all(norms <= task.options.max_step + 1e-9)
    assert result.tree_edges is not None and result.tree_edges.shape[1:] == (2, 3)


def test_sst_refused_with_one_line(dragging):
    from rope_planning.errors import RopePlanningError

    task, scene = dragging
    with pytest.raises(RopePlanningError, match="SST"):
        _planner(task, scene, PlannerConfig(planner="SST")).plan(scene.start, math.inf, max_extensions=10)


def test_plan_needs_a_bound(dragging):
    task, scene = dragging
    with pytest.raises(ValueError, match="finite time_limit or max_extensions"):
        _planner(task, scene).plan(scene.start, math.inf)


def test_planned_gripper_moves_are_collision_free(dragging):
    from rope_planning.tasks.feasibility import action_valid

    task, scene = dragging
    result = _planner(task, scene).plan(scene.start, math.inf, seed=0, max_extensions=BUDGET)
    assert result.status == "exact"
    world = scene.collision_world()
    for s, a in zip(result.planned_states[:-1], result.actions):
        assert action_valid(task, s, a, world)


def test_always_reject_classifier_reports_not_progressing(dragging):
    task, scene = dragging
    clf = ConstantClassifier(task.name, p=0.5)  # p <= threshold is a rejection
    config = SearchConfig(max_consecutive_rejections=12)
    ompl = OmplPlanner(task, scene.obstacles, scene.goal, FollowTheLeaderDynamics(task),
                       ClassifierGate(clf, scene.obstacles, 0.5), config)
    result = ompl.plan(scene.start, math.inf, seed=0, max_extensions=BUDGET)
    assert result.status == "not_progressing"
    assert result.tree_size == 1  # no rejected edge entered the tree
    assert result.stats["rejected"] == 12 and result.stats["accepted"] == 0
    assert result.stats["extensions"] == 12 + result.stats["invalid"]  # stopped at the 12th rejection
    assert clf.calls == 12


def test_extension_budget_stops_the_search(dragging):
    task, scene = dragging
    result = _planner(task, scene, goal=_unreachable(task)).plan(scene.start, math.inf, seed=3, max_extensions=300)
    assert result.status == "approximate"
    assert result.stats["extensions"] == 300  # RRT: one propagator call per iteration, checked before each
    assert 1 < result.tree_size <= 301


def test_time_limit_stops_on_the_clock(dragging, monkeypatch):
    """Wall-clock mode (the default of trials): the search stops once `time_limit` has passed. A fake
    clock ticking 1 ms per reading makes the count exact: one reading per OMPL iteration."""
    task, scene = dragging
    monkeypatch.setattr(ompl_module, "time", FakeClock(1e-3))
    result = _planner(task, scene, goal=_unreachable(task)).plan(scene.start, 0.25, seed=3)
    assert result.status == "approximate"
    assert 240 <= result.stats["extensions"] <= 250
    capped = _planner(task, scene, goal=_unreachable(task)).plan(scene.start, 0.25, seed=3, max_extensions=100)
    assert capped.stats["extensions"] == 100  # whichever bound comes first


def _fingerprint(result):
    """Everything a plan is: status, actions, predicted states, tree (bytes), counters."""
    return (result.status, result.actions.tobytes(), result.planned_states.tobytes(), result.tree_size,
            result.tree_edges.tobytes(), tuple(sorted(result.stats.items())))


@pytest.mark.parametrize("goal", ["reachable", "unreachable"])
def test_same_seed_same_plan_in_any_order(dragging, goal):
    """Seeds take effect per plan: two plans with one seed are identical, byte for byte, whether made
    first or after other plans (another seed, another planner, another scene), in either order, on
    the same planner object or a fresh one. Unreachable goal: the plan the extension budget cut."""
    task, scene = dragging
    target = scene.goal if goal == "reachable" else _unreachable(task)
    budget = BUDGET if goal == "reachable" else 400

    def plan(seed, ompl=None):
        return _fingerprint((ompl or _planner(task, scene, goal=target)).plan(scene.start, math.inf, seed=seed,
                                                                             max_extensions=budget))

    shared = _planner(task, scene, goal=target)
    first5, first6 = plan(5, shared), plan(6, shared)
    other_task = make_task("dual")
    other = generate_scene(other_task, "cluttered", 0)
    _planner(other_task, other, PlannerConfig(planner="KPIECE1")).plan(other.start, math.inf, seed=5,
                                                                        max_extensions=500)
    assert plan(6) == first6 and plan(5) == first5  # reverse order, fresh planners, after an unrelated plan
    assert plan(5, shared) == first5 and plan(6, shared) == first6
    # different seeds give different plans
    assert len({first5[1], first6[1], plan(7)[1]}) == 3


@pytest.mark.parametrize("k", [1, 4])
def test_candidates_per_extension_share_one_model_call(dragging, k):
    task, scene = dragging
    ompl = _planner(task, scene, PlannerConfig(candidates_per_extension=k))
    dyn = ompl.dynamics
    result = ompl.plan(scene.start, math.inf, seed=2, max_extensions=BUDGET)
    assert result.status == "exact"
    st = result.stats
    model_calls_in_search = dyn.calls - len(result.actions)  # rollout of the plan: one call per action
    assert model_calls_in_search <= st["extensions"]
    assert st["candidates"] <= k * model_calls_in_search
    if k > 1:
        assert st["candidates"] > model_calls_in_search
    # k > 1 draws its extra candidates from the seed too
    assert _fingerprint(_planner(task, scene, PlannerConfig(candidates_per_extension=k)).plan(
        scene.start, math.inf, seed=2, max_extensions=BUDGET)) == _fingerprint(result)


def test_dual_arm_plan_respects_gripper_distance():
    task = make_task("dual")
    scene = generate_scene(task, "cluttered", 0)
    result = _planner(task, scene).plan(scene.start, math.inf, seed=0, max_extensions=BUDGET)
    assert result.status == "exact"
    gaps = np.linalg.norm(np.diff(task.grippers(result.planned_states), axis=1)[:, 0], axis=-1)
    assert np.all(gaps <= task.options.max_gripper_distance + 1e-9)


def test_collision_gate_rejects_penetrating_predictions():
    from rope_planning.geometry.obstacles import Obstacle

    task = make_task("dragging")
    scene = generate_scene(task, "free", 1)
    ob = Obstacle(kind="box", pos=[0.3, -0.4, 0.05], size=[0.05, 0.05, 0.05], yaw=0.0, name="box")
    gate = CollisionGate(task, [ob])
    inside = scene.start.copy()
    inside[3:6] = [ob.pos[0], ob.pos[1], task.rope.radius]  # one rope point inside the box
    ok = gate.accept(np.stack([scene.start, scene.start]), np.zeros((2, 2)), np.stack([scene.start, inside]), None)
    assert ok.tolist() == [True, False]


def test_ensemble_gate_rejects_disagreement_above_threshold():
    gate = EnsembleGate(threshold=1e-3)
    x = np.zeros((3, 33))
    assert gate.accept(x, np.zeros((3, 2)), x, np.array([0.0, 1e-3, 2e-3])).tolist() == [True, True, False]
    with pytest.raises(ValueError):
        gate.accept(x, np.zeros((3, 2)), x, None)


def test_ompl_planner_refuses_the_batched_planner_by_name(dragging):
    from rope_planning.errors import RopePlanningError

    task, scene = dragging
    with pytest.raises(RopePlanningError, match="not an OMPL planner"):
        _planner(task, scene, PlannerConfig(planner="batched_rrt"))
