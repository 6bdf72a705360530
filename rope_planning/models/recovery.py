"""Recovery network: scores actions by the probability that they lead back to trusted states.

The network is trained on the recovery probability of states (the label:
`rope_planning.learning.recovery_labels`). The network sees a stuck state and an action (plus the signed
distance of the obstacles at the gripper and rope points) and predicts the recovery probability
of the state the action leads to.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy.special import expit
from torch import nn

from rope_planning.geometry.obstacles import Obstacle
from rope_planning.models.checkpoint import CheckpointedModel, restore_checkpoint
from rope_planning.models.checkpoint_checks import check_trained_with
from rope_planning.models.config import RecoveryModelConfig, config_from_dict
from rope_planning.models.features import sdf_feature_dim, sdf_features, to_local
from rope_planning.models.networks import EnsembleMLP, Normalizer
from rope_planning.tasks import Task


class RecoveryNet(nn.Module):
    """features [B, F] -> logit [B] of the recovery probability."""

    def __init__(self, in_dim: int, config: RecoveryModelConfig):
        super().__init__()
        self.norm = Normalizer(in_dim)
        self.mlp = EnsembleMLP(in_dim, 1, config.hidden, 1, 0.0, config.train.seed)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.mlp(self.norm(x)[None])[0, :, 0]


class LearnedRecovery(CheckpointedModel):
    """Implements `RecoveryModel`."""

    kind = "recovery"

    def __init__(self, task: Task, config: RecoveryModelConfig, dataset_id: str = ""):
        self.task = task
        self.config = config
        self.dataset_id = dataset_id
        self.meta: dict[str, Any] = {}
        self.net = RecoveryNet(task.state_dim + task.action_dim + sdf_feature_dim(task, True), config)
        self.net.eval()

    @property
    def task_name(self) -> str:
        return self.task.name

    def features(self, states: np.ndarray, actions: np.ndarray, obstacles: Any) -> np.ndarray:
        """[B, S], [B, A], obstacles (shared or per sample) -> [B, F] float32."""
        states = np.asarray(states, dtype=np.float32)
        local, _ = to_local(self.task, states)
        env = sdf_features(self.task, states, obstacles, gradient=True)
        return np.concatenate([local, np.asarray(actions, dtype=np.float32), env], axis=1)

    @torch.no_grad()
    def recovery_probability(self, states: np.ndarray, actions: np.ndarray,
                             obstacles: list[Obstacle]) -> np.ndarray:
        """[B, S], [B, A], obstacles -> [B] predicted recovery probability in [0, 1]."""
        if np.shape(states)[-1] != self.task.state_dim:
            raise ValueError(f"states must be [B, {self.task.state_dim}], got {np.shape(states)}")
        x = torch.from_numpy(self.features(states, actions, obstacles)).to(self.device)
        return expit(self.net(x).cpu().numpy())


def load_recovery(path: str | Path, task: Task | None = None, dynamics: Any = None,
                  classifier: Any = None) -> LearnedRecovery:
    """Load a recovery run directory or checkpoint; `dynamics` / `classifier`, when given, must be the
    checkpoints it was trained against (recorded SHA-256s)."""
    model = restore_checkpoint(path, LearnedRecovery.kind, task, lambda t, meta: LearnedRecovery(
        t, config_from_dict(meta["config"], "recovery"), meta["dataset_id"]))
    check_trained_with(model, "dynamics", dynamics)
    check_trained_with(model, "classifier", classifier)
    return model
