"""The contracts between learned models and the planner: batched functions on numpy arrays.

Shapes: B = batch, S = task.state_dim, A = task.action_dim. Units: metres. Every model is built
for one task (`task_name`) and refuses states of another size.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from rope_planning.geometry.obstacles import Obstacle


@runtime_checkable
class DynamicsModel(Protocol):
    """s' = f(s, a): one action of the task's duration."""

    task_name: str

    def predict(self, states: np.ndarray, actions: np.ndarray,
                obstacles: list[Obstacle] | None = None) -> np.ndarray:
        """[B, S], [B, A] -> predicted next states [B, S]. `obstacles` is used only by
        environment-conditioned ("full dynamics") models and ignored by the others."""
        ...

    def predict_with_uncertainty(self, states: np.ndarray, actions: np.ndarray,
                                 obstacles: list[Obstacle] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """-> (mean [B, S], epistemic disagreement [B]: trace of the ensemble/dropout covariance, m^2;
        zeros for a deterministic single model)."""
        ...


@runtime_checkable
class ReliabilityClassifier(Protocol):
    """p(the dynamics prediction of this transition is reliable) in this environment."""

    task_name: str

    def p_reliable(self, states: np.ndarray, actions: np.ndarray, predicted: np.ndarray,
                   obstacles: list[Obstacle]) -> np.ndarray:
        """[B, S] current, [B, A] action, [B, S] predicted next, scene obstacles -> [B] in [0, 1].

        `LearnedClassifier` also takes `disagreement=[B]` (the dynamics' disagreement, m^2) when its
        `needs_disagreement` is true; without it the classifier computes it with its own dynamics."""
        ...


@runtime_checkable
class RecoveryModel(Protocol):
    """Scores actions by the predicted probability that they lead back to trusted states."""

    task_name: str

    def recovery_probability(self, states: np.ndarray, actions: np.ndarray,
                             obstacles: list[Obstacle]) -> np.ndarray:
        """[B, S], [B, A], obstacles -> [B] predicted recovery probability."""
        ...


class ModelSet(Protocol):
    """The models a planning method reads, by role; any may be None (absent). `ModelBundle` (the
    learned models of a directory) and `planning.kinematic_models` satisfy it."""

    @property
    def dynamics(self) -> DynamicsModel | None: ...

    @property
    def classifier(self) -> ReliabilityClassifier | None: ...

    @property
    def recovery(self) -> RecoveryModel | None: ...

    @property
    def full_dynamics(self) -> DynamicsModel | None: ...
