"""Recovery: the one action taken when the gated planner is not progressing."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from rope_planning.geometry.collision import CollisionWorld
from rope_planning.models.interfaces import RecoveryModel
from rope_planning.tasks.feasibility import sample_valid_action, sample_valid_actions
from rope_planning.tasks.base import Task


class RecoveryPolicy(Protocol):
    name: str

    def choose(self, state: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, float | None]:
        """-> (action [A] to execute from `state` [S], its predicted recovery probability or None)."""
        ...


class LearnedRecoveryPolicy:
    """Sample valid actions, take the one with the highest predicted recovery probability plus a
    little noise (reference: 32 samples)."""

    name = "learned"

    def __init__(self, task: Task, model: RecoveryModel, world: CollisionWorld, samples: int = 32,
                 noise: float = 0.02):
        self.task = task
        self.model = model
        self.world = world
        self.samples = samples
        self.noise = noise

    def choose(self, state: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, float | None]:
        actions = sample_valid_actions(self.task, state, rng, self.samples, self.world)
        states = np.repeat(np.asarray(state, dtype=float)[None], len(actions), axis=0)
        p = np.asarray(self.model.recovery_probability(states, actions, self.world.obstacles), dtype=float)
        best = int(np.argmax(p + rng.normal(0.0, self.noise, len(p))))
        return actions[best], float(p[best])


class RandomRecovery:
    """A random valid action (the `random recovery` baseline)."""

    name = "random"

    def __init__(self, task: Task, world: CollisionWorld):
        self.task = task
        self.world = world

    def choose(self, state: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, float | None]:
        return sample_valid_action(self.task, state, rng, self.world), None
