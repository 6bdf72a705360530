"""Action feasibility and valid random actions: gripper targets inside the workspace and the task's
constraints, straight gripper paths clear of obstacles by `task.gripper_clearance` (python-fcl; no
simulator). Data collection, recovery sampling and the planners share these rules."""

from __future__ import annotations

import numpy as np

from rope_planning.geometry.collision import CollisionWorld
from rope_planning.tasks.base import Task


def action_valid(task: Task, state: np.ndarray, action: np.ndarray, world: CollisionWorld | None) -> bool:
    """Whether `action` [A] from `state` [S] keeps the grippers feasible and collision-free."""
    start = task.grippers(state)
    target = task.gripper_targets(state, action)
    if not task.constraints_ok(target):
        return False
    if world is None or len(world) == 0:
        return True
    r = task.gripper_clearance
    return not any(world.segment_in_collision(a, b, r) for a, b in zip(start, target))


def sample_valid_action(task: Task, state: np.ndarray, rng: np.random.Generator,
                        world: CollisionWorld | None = None, previous: np.ndarray | None = None,
                        repeat_prob: float = 0.0, max_tries: int = 200) -> np.ndarray:
    """A random valid action [A]; repeats `previous` with probability `repeat_prob` if still valid.

    Falls back to the zero action (always valid from a valid state) when nothing valid is found.
    """
    if previous is not None and rng.random() < repeat_prob and action_valid(task, state, previous, world):
        return np.asarray(previous, dtype=float).copy()
    for _ in range(max_tries):
        a = task.sample_action(rng)
        if action_valid(task, state, a, world):
            return a
    return np.zeros(task.action_dim)


def sample_valid_actions(task: Task, state: np.ndarray, rng: np.random.Generator, n: int,
                         world: CollisionWorld | None = None) -> np.ndarray:
    """`n` independent valid random actions [n, A] (recovery sampling)."""
    return np.stack([sample_valid_action(task, state, rng, world) for _ in range(n)])
