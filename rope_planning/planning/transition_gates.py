"""Transition gates: which predicted transitions the planner may add to its tree.

A gate sees a batch of transitions (state [B, S], action [B, A], predicted next state [B, S], the
dynamics' disagreement [B] in m^2) and returns a boolean mask [B] of accepted ones.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from rope_planning.geometry.obstacles import Obstacle
from rope_planning.geometry.sdf import scene_sdf
from rope_planning.models.fast_classifier import fast_classifier
from rope_planning.models.interfaces import ReliabilityClassifier
from rope_planning.tasks.base import Task


class TransitionGate(Protocol):
    name: str
    needs_uncertainty: bool  # whether `accept` uses the disagreement (costlier prediction)

    def accept(self, states: np.ndarray, actions: np.ndarray, predicted: np.ndarray,
               disagreement: np.ndarray | None) -> np.ndarray:
        """-> [B] bool, True where the transition may be used."""
        ...


class AcceptAll:
    """No gate: every predicted transition is trusted (the `no-classifier` baseline)."""

    name = "none"
    needs_uncertainty = False

    def accept(self, states: np.ndarray, actions: np.ndarray, predicted: np.ndarray,
               disagreement: np.ndarray | None) -> np.ndarray:
        return np.ones(len(states), dtype=bool)


class ClassifierGate:
    """Accept when the reliability classifier's p(reliable) is above `threshold`
    (`Task.accept_threshold`, 0.5 as in the reference).
    A learned classifier is evaluated through its numpy twin (models/fast_classifier.py) unless `fast=False`."""

    name = "classifier"

    def __init__(self, classifier: ReliabilityClassifier, obstacles: list[Obstacle],
                 threshold: float = Task.accept_threshold, fast: bool = True):
        self.classifier = fast_classifier(classifier) if fast else classifier
        self.obstacles = list(obstacles)
        self.threshold = threshold
        # A classifier fed the ensemble spread gets it from the prediction the planner makes anyway,
        # instead of running the dynamics a second time.
        self.needs_uncertainty = bool(getattr(classifier, "needs_disagreement", False))

    def accept(self, states: np.ndarray, actions: np.ndarray, predicted: np.ndarray,
               disagreement: np.ndarray | None) -> np.ndarray:
        if self.needs_uncertainty:
            p = self.classifier.p_reliable(states, actions, predicted, self.obstacles, disagreement=disagreement)
        else:
            p = self.classifier.p_reliable(states, actions, predicted, self.obstacles)
        return np.asarray(p) > self.threshold


class EnsembleGate:
    """Accept when the dynamics ensemble's disagreement (m^2) is at most `threshold`."""

    name = "ensemble"
    needs_uncertainty = True

    def __init__(self, threshold: float):
        self.threshold = threshold

    def accept(self, states: np.ndarray, actions: np.ndarray, predicted: np.ndarray,
               disagreement: np.ndarray | None) -> np.ndarray:
        if disagreement is None:
            raise ValueError("EnsembleGate needs the dynamics disagreement")
        return np.asarray(disagreement) <= self.threshold


class CollisionGate:
    """Accept when no predicted rope point penetrates an obstacle (signed distance >= rope radius)."""

    name = "collision"
    needs_uncertainty = False

    def __init__(self, task: Task, obstacles: list[Obstacle]):
        self.task = task
        self.obstacles = list(obstacles)

    def accept(self, states: np.ndarray, actions: np.ndarray, predicted: np.ndarray,
               disagreement: np.ndarray | None) -> np.ndarray:
        if not self.obstacles:
            return np.ones(len(states), dtype=bool)
        d = scene_sdf(self.task.rope_points(predicted), self.obstacles)
        return d.min(axis=-1) >= self.task.rope.radius
