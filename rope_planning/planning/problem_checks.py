"""Refuse bad planning problems before any planning, with one clear line each."""

from __future__ import annotations

import numpy as np

from rope_planning.errors import RopePlanningError
from rope_planning.scenes.scene import Scene
from rope_planning.tasks.base import Task


def goal_bounds(task: Task) -> np.ndarray:
    """[2, 3] box (m) the goal point can reach: the workspace grown by the rope length (z kept for
    planar tasks, whose goal is checked in x, y only)."""
    lo, hi = task.workspace
    margin = np.full(3, task.rope.length)
    if task.goal_planar:
        margin[2] = 0.0
    return np.stack([lo - margin, hi + margin])


def check_problem(task: Task, scene: Scene) -> None:
    """Raise RopePlanningError when `scene` cannot be planned for `task`: another task, a start in
    collision, a goal inside an obstacle or out of reach."""
    if scene.task != task.name:
        raise RopePlanningError(f"the scene is for task {scene.task!r}, not {task.name!r}")
    goal = np.asarray(scene.goal, dtype=float)
    if goal.shape == (3,) and np.isfinite(goal).all():
        lo, hi = goal_bounds(task)
        dims = slice(0, 2) if task.goal_planar else slice(0, 3)
        if np.any(goal[dims] < lo[dims]) or np.any(goal[dims] > hi[dims]):
            raise RopePlanningError(f"goal {np.round(goal, 3).tolist()} is out of bounds (reachable: "
                                    f"{np.round(lo[dims], 2).tolist()} to {np.round(hi[dims], 2).tolist()})")
    scene.validate()  # SceneError (a RopePlanningError): start in collision, goal inside an obstacle
