"""Numpy twin of the `sdf`-encoder reliability classifier (see fast_inference.py for the folding):
the local frame and the input normalisation folded into the first layer, no torch per query.
Evaluated in float64 as the reference path is (its member logits cancel in the mean), so it gives the
reference's probabilities to 1e-9 (tests/test_fast_paths.py)."""

from __future__ import annotations

from typing import Any

import numpy as np

from rope_planning.models.fast_inference import NumpyEnsembleMLP, _fold_input, _numpy, origin_matrix
from rope_planning.models.features import contact_feature_dim, contact_from_sdf, points, sdf_at_points, transition_sdf


class FastClassifier:
    """Numpy twin of a `LearnedClassifier` with the `sdf` encoder; implements `ReliabilityClassifier`."""

    def __init__(self, model: Any, frame: np.ndarray):
        self.model, self.task = model, model.task
        cfg, net = model.config, model.net
        S, A = self.task.state_dim, self.task.action_dim
        self.gradient, self.use_disagreement = cfg.sdf_gradient, cfg.use_disagreement
        self.threshold = model.threshold
        layers = _fold_input([(_numpy(w), _numpy(b)) for w, b in net.mlp._layers], net.norm)
        w0, b0 = layers[0]
        w0 = w0.copy()
        wx, wp = w0[:, :S].copy(), w0[:, S:2 * S]
        # features: x_local = x (I - C), predicted_local = p - x C
        w0[:, :S] = np.einsum("ij,kjh->kih", np.eye(S) - frame, wx) - np.einsum("ij,kjh->kih", frame, wp)
        self.mlp = NumpyEnsembleMLP([(w0, b0), *layers[1:]], np.float64)
        self._in = {}
        self.contact, self.margin = cfg.contact_features, cfg.contact_margin
        end = self.mlp.in_dim - (1 if self.use_disagreement else 0)
        self._contact = end - (contact_feature_dim(self.task) if self.contact else 0)
        self._env = (2 * S + A, self._contact)

    @property
    def task_name(self) -> str:
        return self.task.name

    @property
    def needs_disagreement(self) -> bool:
        return self.use_disagreement

    def logits(self, states: np.ndarray, actions: np.ndarray, predicted: np.ndarray, obstacles: Any,
               disagreement: np.ndarray | None = None) -> np.ndarray:
        """[B, S], [B, A], [B, S] -> [B] logits (float64)."""
        S = self.task.state_dim
        b = len(states)
        if np.shape(states) != (b, S) or np.shape(predicted) != (b, S):
            raise ValueError(f"states and predicted must be [B, {S}], got {np.shape(states)}, {np.shape(predicted)}")
        inp = self._in.get(b)
        if inp is None:
            inp = self._in[b] = np.empty((b, self.mlp.in_dim), dtype=np.float64)
        inp[:, :S] = states
        inp[:, S:2 * S] = predicted
        inp[:, 2 * S:self._env[0]] = actions
        e0, e1 = self._env
        d = transition_sdf(self.task, states, predicted, obstacles) if self.contact else None
        if e1 > e0 and d is not None and not self.gradient:
            inp[:, e0:e1] = d[:, :2].reshape(b, -1)
        elif e1 > e0:
            both = np.concatenate([points(self.task, np.asarray(states, dtype=np.float64)),
                                   points(self.task, np.asarray(predicted, dtype=np.float64))], axis=1)
            inp[:, e0:e1] = sdf_at_points(both, obstacles, self.gradient)
        if d is not None:
            inp[:, self._contact:self._contact + contact_feature_dim(self.task)] = contact_from_sdf(
                self.task, d, self.margin)
        if self.use_disagreement:
            if disagreement is None:
                disagreement = self.model.features(states, actions, predicted, obstacles)[0][:, -1]
                inp[:, -1] = disagreement
            else:
                inp[:, -1] = np.log10(np.asarray(disagreement, dtype=np.float64) + 1e-8)
        out = self.mlp(inp)[:, :, 0]
        return out[0].copy() if len(out) == 1 else out.mean(0)

    def p_reliable(self, states: np.ndarray, actions: np.ndarray, predicted: np.ndarray, obstacles: Any,
                   disagreement: np.ndarray | None = None) -> np.ndarray:
        """[B, S], [B, A], [B, S], obstacles -> [B] p(reliable) (float64)."""
        z = self.logits(states, actions, predicted, obstacles, disagreement).astype(np.float64)
        return 0.5 + 0.5 * np.tanh(0.5 * z)  # the logistic function without exp overflow at |z| > 709


def fast_classifier(model: Any) -> Any:
    """The numpy twin of a `LearnedClassifier` when it has one, else `model` itself."""
    cfg = getattr(model, "config", None)
    if getattr(model, "kind", None) != "classifier" or not hasattr(model, "net") \
            or getattr(cfg, "encoder", None) != "sdf":
        return model
    frame = origin_matrix(model.task)
    return model if frame is None else FastClassifier(model, frame)
