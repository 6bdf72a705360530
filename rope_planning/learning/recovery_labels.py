"""The recovery label (as in the reference): the recovery probability of a state.

Sample `n` valid actions, propagate each with the dynamics, and take the fraction the classifier
accepts (p > `Task.accept_threshold`). A state with probability 0 is "stuck".
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rope_planning.geometry.collision import CollisionWorld
from rope_planning.geometry.obstacles import Obstacle
from rope_planning.models.features import per_sample_obstacles
from rope_planning.tasks import Task
from rope_planning.tasks.feasibility import sample_valid_actions

ACCEPT = Task.accept_threshold  # the planner's classifier threshold


class WorldCache:
    """One `CollisionWorld` per obstacle list (keyed by the list object)."""

    def __init__(self) -> None:
        self._worlds: dict[int, tuple[list[Obstacle], CollisionWorld | None]] = {}

    def __call__(self, obstacles: list[Obstacle]) -> CollisionWorld | None:
        hit = self._worlds.get(id(obstacles))
        if hit is None or hit[0] is not obstacles:
            hit = (obstacles, CollisionWorld(obstacles) if obstacles else None)
            self._worlds[id(obstacles)] = hit
        return hit[1]


def true_recovery_probability(dynamics: Any, classifier: Any, task: Task, states: np.ndarray, obstacles: Any,
                              rng: np.random.Generator, n: int = 32, worlds: WorldCache | None = None
                              ) -> np.ndarray:
    """The label: fraction of `n` sampled valid actions from each state [B, S] that the classifier
    accepts after propagating with the dynamics -> [B]."""
    states = np.asarray(states, dtype=np.float32)
    obs = per_sample_obstacles(obstacles, len(states))
    worlds = worlds or WorldCache()
    actions = np.concatenate([sample_valid_actions(task, s, rng, n, worlds(o)) for s, o in zip(states, obs)])
    rep_states = np.repeat(states, n, axis=0)
    rep_obs = [o for o in obs for _ in range(n)]
    out = []
    for i in range(0, len(rep_states), 4096):
        sl = slice(i, i + 4096)
        pred = dynamics.predict(rep_states[sl], actions[sl], rep_obs[sl])
        out.append(classifier.p_reliable(rep_states[sl], actions[sl], pred, rep_obs[sl]) > ACCEPT)
    return np.concatenate(out).reshape(len(states), n).mean(1)
