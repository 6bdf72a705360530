"""Seeded scene generation: the same (task, kind, seed) always gives the same scene."""

from __future__ import annotations

import numpy as np

from rope_planning.geometry.obstacles import Obstacle
from rope_planning.geometry.sdf import scene_sdf
from rope_planning.scenes.scene import Scene, start_problem
from rope_planning.sim.rope_env import RopeEnv
from rope_planning.tasks import Task

SCENE_KINDS = ("free", "cluttered")


def settled_start(task: Task, rng: np.random.Generator, seconds: float = 1.0) -> np.ndarray:
    """Sample a start guess and let it come to rest in free space; [S]."""
    guess = task.sample_start(rng)
    env = RopeEnv(task, Scene(task.name, [], guess, task.goal_region.mean(0), kind="free"))
    env.settle(seconds)
    return env.get_state()


def sample_goal(task: Task, rng: np.random.Generator, obstacles: list[Obstacle], clearance: float) -> np.ndarray:
    lo, hi = task.goal_region
    for _ in range(1000):
        goal = rng.uniform(lo, hi)
        if not obstacles or scene_sdf(goal, obstacles) > clearance:
            return goal
    raise RuntimeError("could not place a collision-free goal")


def generate_scene(task: Task, kind: str, seed: int, clearance: float = 0.03) -> Scene:
    """A scene of `kind` ('free' or 'cluttered'): start settled, obstacles clear of start and goal."""
    if kind not in SCENE_KINDS:
        raise ValueError(f"unknown scene kind {kind!r} (expected one of {', '.join(SCENE_KINDS)})")
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5CE7E]))
    start = settled_start(task, rng)
    obstacles: list[Obstacle] = []
    goal = sample_goal(task, rng, [], clearance)
    if kind == "cluttered":
        for candidate in task.sample_obstacles(rng):
            trial = obstacles + [candidate]
            if start_problem(task, trial, start, clearance) or scene_sdf(goal, trial) <= clearance:
                continue
            obstacles = trial
    return Scene(task=task.name, obstacles=obstacles, start=start, goal=goal, kind=kind, seed=seed,
                 task_config=task.config())
