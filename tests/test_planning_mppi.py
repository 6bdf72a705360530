"""MPPI's passes are bounded by counts, and its samples come from the seed given to `plan`."""

import math

import numpy as np

from rope_planning.planning import MppiConfig
from rope_planning.planning.kinematic_models import FollowTheLeaderDynamics
from rope_planning.planning.mppi_planner import MppiPlanner
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task

CONFIG = MppiConfig(samples=32, horizon=4, iterations=3)


def _mppi(task, scene):
    return MppiPlanner(task, scene.obstacles, scene.goal, FollowTheLeaderDynamics(task), CONFIG)


def test_same_seed_same_action_different_seed_different_action():
    task = make_task("dragging")
    scene = generate_scene(task, "free", 2)

    def action(seed):
        return _mppi(task, scene).plan(scene.start, math.inf, seed=seed, max_extensions=100).actions.tobytes()

    a5, a6 = action(5), action(6)
    assert action(6) == a6 and action(5) == a5  # either order, after other plans
    assert a5 != a6


def test_extension_budget_bounds_the_passes():
    task = make_task("dragging")
    scene = generate_scene(task, "free", 2)
    planner = _mppi(task, scene)
    one = planner.plan(scene.start, math.inf, seed=0, max_extensions=CONFIG.horizon)
    assert one.stats["passes"] == 1 and one.stats["extensions"] == CONFIG.horizon
    full = _mppi(task, scene).plan(scene.start, math.inf, seed=0, max_extensions=10 ** 6)
    assert full.stats["passes"] == CONFIG.iterations
    assert full.actions.shape == (1, task.action_dim) and np.all(np.isfinite(full.planned_states))
