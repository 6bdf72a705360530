"""The batched RRT (planner: batched_rrt) on kinematic rope models: it solves the toy problems the OMPL
planner solves, respects gripper validity and the gate, books extensions as OMPL RRT does, and a seed
fixes its plan. Every plan is bounded by a count of extensions, never by the clock (except the fake-clock test)."""

import math

import numpy as np
import pytest

from rope_planning.errors import RopePlanningError
from rope_planning.planning import PlannerConfig, load_planner_config, make_method
from rope_planning.planning import batched_rrt as batched_module
from rope_planning.planning.batched_rrt import BatchedRrtPlanner
from rope_planning.planning.batched_validity import check_many
from rope_planning.planning.clearance_map import ClearanceMap
from rope_planning.planning.kinematic_models import ConstantClassifier, FollowTheLeaderDynamics, kinematic_models
from rope_planning.planning.methods import MethodContext
from rope_planning.planning.plan_result import rollout_plan
from rope_planning.planning.transition_gates import AcceptAll, ClassifierGate
from rope_planning.planning.tree_neighbours import TreeNeighbours
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task
from fake_clock import FakeClock

BUDGET = 20_000
_SCENES = {"dragging": ("cluttered", 1), "dual": ("cluttered", 0)}  # the OMPL tests' toy problems
_CACHE = {}


def _problem(name):
    if name not in _CACHE:
        task = make_task(name)
        scene = generate_scene(task, *_SCENES[name])
        _CACHE[name] = task, scene, ClearanceMap(task, scene.obstacles, PlannerConfig().search.clearance_resolution)
    return _CACHE[name]


def _planner(name, gate=None, goal=None, **settings):
    task, scene, clearance = _problem(name)
    config = PlannerConfig(planner="batched_rrt", **settings)
    return BatchedRrtPlanner(task, scene.obstacles, scene.goal if goal is None else goal,
                             FollowTheLeaderDynamics(task), gate or AcceptAll(), config.search, clearance=clearance)


def _unreachable(task):
    return np.array([-0.7, 0.75, task.rope.radius])


@pytest.mark.parametrize("name", ["dragging", "dual"])
@pytest.mark.parametrize("batch, fraction", [(16, 0.0), (128, 0.0), (64, 0.25)])
def test_batched_rrt_reaches_goal_with_valid_moves(name, batch, fraction):
    from rope_planning.tasks.feasibility import action_valid

    task, scene, _ = _problem(name)
    planner = _planner(name, batch_size=batch, batch_tree_fraction=fraction)
    result = planner.plan(scene.start, math.inf, seed=1, max_extensions=BUDGET)
    assert result.status == "exact", result.stats
    assert result.stats["extensions"] < BUDGET
    assert result.predicted_distance <= task.goal_tolerance
    assert len(result.actions) >= 1 and result.tree_size > len(result.actions)
    fixed_rounds = math.ceil(result.stats["extensions"] / batch)
    assert result.stats["rounds"] == fixed_rounds if fraction == 0 else result.stats["rounds"] > fixed_rounds
    np.testing.assert_allclose(result.planned_states, rollout_plan(planner.dynamics, scene.start, result.actions),
                               atol=1e-9)
    np.testing.assert_allclose(task.clip_action(result.actions), result.actions, atol=1e-12)  # admissible
    world = scene.collision_world()
    for s, a in zip(result.planned_states[:-1], result.actions):
        assert action_valid(task, s, a, world)
    if name == "dual":
        gaps = np.linalg.norm(np.diff(task.grippers(result.planned_states), axis=1)[:, 0], axis=-1)
        assert np.all(gaps <= task.options.max_gripper_distance + 1e-9)
    assert result.tree_edges.shape[1:] == (2, 3) and len(result.tree_edges) == result.tree_size - 1


def test_always_reject_classifier_reports_not_progressing():
    task, scene, _ = _problem("dragging")
    clf = ConstantClassifier(task.name, p=0.5)
    result = _planner("dragging", ClassifierGate(clf, scene.obstacles, 0.5), max_consecutive_rejections=12,
                      batch_tree_fraction=0.0).plan(
        scene.start, math.inf, seed=0, max_extensions=BUDGET)
    assert result.status == "not_progressing"
    assert result.tree_size == 1 and len(result.actions) == 0
    assert result.stats["rejected"] == 12 and result.stats["accepted"] == 0
    assert result.stats["extensions"] == 12 + result.stats["invalid"]  # booked up to the 12th rejection
    assert clf.calls == result.stats["rounds"] == 1  # one gate call for the whole round of 64


class _EastOnly:
    """Accepts only transitions whose action moves the (first) gripper in +x; remembers batch sizes."""

    name, needs_uncertainty = "east", False

    def __init__(self):
        self.batches = []

    def accept(self, states, actions, predicted, disagreement):
        self.batches.append(len(states))
        return actions[:, 0] >= 0.0


def test_gate_decides_every_edge():
    task, scene, _ = _problem("dragging")
    gate = _EastOnly()
    result = _planner("dragging", gate, goal=_unreachable(task), max_consecutive_rejections=10 ** 6,
                      batch_tree_fraction=0.0).plan(
        scene.start, math.inf, seed=4, max_extensions=640)
    assert result.status == "approximate" and len(result.actions) >= 1
    assert np.all(result.actions[:, 0] >= 0.0)
    st = result.stats
    assert st["accepted"] == result.tree_size - 1 and st["rejected"] > 0
    assert st["accepted"] + st["rejected"] + st["invalid"] == st["extensions"] == 640
    assert max(gate.batches) > 1 and sum(gate.batches) == st["candidates"]  # one gate call per round
    assert len(gate.batches) == st["rounds"] == 10


def test_extension_budget_and_clock_stop_the_search(monkeypatch):
    task, scene, _ = _problem("dragging")
    fixed = {"goal": _unreachable(task), "batch_tree_fraction": 0.0}
    result = _planner("dragging", **fixed).plan(scene.start, math.inf, seed=3, max_extensions=300)
    assert result.status == "approximate"
    assert result.stats["extensions"] == 300 and result.stats["rounds"] == 5  # 4 x 64 + a cut round of 44
    growing = _planner("dragging", goal=_unreachable(task)).plan(scene.start, math.inf, seed=3, max_extensions=300)
    assert growing.stats["extensions"] == 300 and growing.stats["rounds"] > 5  # small rounds from a small tree
    monkeypatch.setattr(batched_module, "time", FakeClock(1e-3))  # one reading per round, plus the first
    timed = _planner("dragging", **fixed).plan(scene.start, 0.0105, seed=3)
    assert timed.stats["rounds"] == 10 and timed.stats["extensions"] == 640


def _fingerprint(result):
    return (result.status, result.actions.tobytes(), result.planned_states.tobytes(), result.tree_size,
            result.tree_edges.tobytes(), tuple(sorted(result.stats.items())))


@pytest.mark.parametrize("goal", ["reachable", "unreachable"])
def test_same_seed_same_plan_in_any_order(goal):
    task, scene, _ = _problem("dragging")
    target = scene.goal if goal == "reachable" else _unreachable(task)
    budget = BUDGET if goal == "reachable" else 500

    def plan(seed, planner=None):
        return _fingerprint((planner or _planner("dragging", goal=target)).plan(
            scene.start, math.inf, seed=seed, max_extensions=budget))

    shared = _planner("dragging", goal=target)
    first5, first6 = plan(5, shared), plan(6, shared)
    _planner("dual").plan(_problem("dual")[1].start, math.inf, seed=5, max_extensions=300)
    assert plan(6) == first6 and plan(5) == first5
    assert plan(5, shared) == first5
    assert len({first5[1], first6[1], plan(7)[1]}) == 3


@pytest.mark.parametrize("name", ["dragging", "dual"])
def test_check_many_agrees_with_clearance_map_row_by_row(name):
    task, scene, clearance = _problem(name)
    rng = np.random.default_rng(0)
    lo, hi = task.workspace
    n = 300
    states = np.repeat(scene.start[None], n, axis=0)
    g = 3 * task.n_grippers
    # grippers spread over the workspace (some near or inside obstacles, some off it), rope as in the scene
    states[:, :g] = rng.uniform(lo - 0.05, hi + 0.05, (n, task.n_grippers, 3)).reshape(n, g)
    if name == "dragging":
        states[:, 2] = scene.start[2]
    actions = task.clip_action(rng.uniform(task.action_low, task.action_high, (n, task.action_dim)))
    ok, targets = check_many(clearance, states, actions)
    expect = [clearance.check(s, a[None]) for s, a in zip(states, actions)]
    assert ok.tolist() == [bool(e[0][0]) for e in expect]
    np.testing.assert_allclose(targets, np.stack([e[1][0] for e in expect]), atol=1e-12)
    assert 0.1 < ok.mean() < 0.95  # both answers occur


def test_tree_neighbours_finds_the_nearest_vertex():
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(3000, 33)) * np.linspace(0.1, 2.0, 33)
    tree = TreeNeighbours(33, capacity=8)
    for chunk in np.array_split(pts, 37):  # grows its storage several times
        tree.add(chunk)
    np.testing.assert_array_equal(tree.points[: tree.n], pts)
    q = rng.normal(size=(200, 33))
    d2 = ((q[:, None] - pts[None]) ** 2).sum(-1)
    found = tree.nearest(q)
    # the nearest, up to float32 rounding of the distances
    np.testing.assert_allclose(d2[np.arange(len(q)), found], d2.min(axis=1), rtol=1e-5)
    assert (found == d2.argmin(axis=1)).mean() > 0.95
    with pytest.raises(ValueError):
        TreeNeighbours(3).nearest(q[:, :3])


def test_round_size_follows_the_tree():
    planner = _planner("dragging")  # batch_size 64, batch_tree_fraction 0.25
    assert [planner.round_size(n) for n in (1, 40, 100, 256, 10_000)] == [8, 10, 25, 64, 64]
    assert _planner("dragging", batch_size=4).round_size(1) == 4
    assert _planner("dragging", batch_tree_fraction=0.0).round_size(1) == 64


def test_planner_choice_from_config_and_method():
    task, scene, _ = _problem("dragging")
    config = load_planner_config(overrides=["planner=batched_rrt", "batch_size=32"])
    assert (config.search.planner, config.search.batch_size) == ("batched_rrt", 32)
    ctx = MethodContext(task, scene, kinematic_models(task), config, scene.collision_world(),
                        np.random.default_rng(0))
    planner, _ = make_method("classifier").build(ctx)
    assert isinstance(planner, BatchedRrtPlanner)
    with pytest.raises(RopePlanningError, match="candidates_per_extension == 1"):
        PlannerConfig(planner="batched_rrt", candidates_per_extension=4)
    with pytest.raises(RopePlanningError, match="batch_size"):
        PlannerConfig(batch_size=0)
