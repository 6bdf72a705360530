"""The planner's vectorised gripper-motion check agrees with the simulator's python-fcl rule."""

import numpy as np
import pytest

from rope_planning.planning.clearance_map import ClearanceMap
from rope_planning.scenes import generate_scene
from rope_planning.tasks.feasibility import action_valid
from rope_planning.tasks import make_task


@pytest.mark.parametrize("task_name,resolution", [("dragging", 0.01), ("dual", 0.02)])
def test_clearance_map_matches_fcl_action_valid(task_name, resolution):
    task = make_task(task_name)
    rng = np.random.default_rng(0)
    lo, hi = task.workspace
    checked = valid = 0
    for seed in range(2):
        scene = generate_scene(task, "cluttered", seed)
        world = scene.collision_world()
        cmap = ClearanceMap(task, scene.obstacles, resolution)
        for _ in range(60):
            state = scene.start.copy()
            if task.n_grippers == 1:
                grippers = rng.uniform(lo, hi, (1, 3))
            else:
                grippers = rng.uniform(lo + 0.2, hi - 0.2) + rng.normal(0.0, 0.15, (2, 3))
            state[: 3 * task.n_grippers] = grippers.ravel()
            actions = np.stack([task.sample_action(rng) for _ in range(6)])
            expect = [action_valid(task, state, a, world) for a in actions]
            assert cmap.actions_valid(state, actions).tolist() == expect
            checked += len(actions)
            valid += sum(expect)
    assert 0.2 * checked < valid < checked  # both outcomes were exercised


def test_targets_are_vectorised_for_registered_tasks():
    for name in ("dragging", "dual"):
        task = make_task(name)
        assert ClearanceMap(task, [])._targets_map is not None
