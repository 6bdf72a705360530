"""Cluster bootstrap over trajectories: confidence intervals of AUROC, rates and ECE, and paired
differences between scores on the same resamples.

Transitions of one trajectory are correlated, so a resample draws trajectories with replacement
and keeps all of their transitions. A resample is a row of trajectory counts `weights [R, T]`
(multinomial, summing to T); every statistic here is computed from per-trajectory sums, so no
transition arrays are materialised per resample. Row `np.ones(T)` gives the plain statistic.
"""

from __future__ import annotations

from typing import Any

import numpy as np

LEVEL = 0.95


def trajectory_index(groups: np.ndarray) -> tuple[np.ndarray, int]:
    """Trajectory id per sample [N] (any labels) -> (dense index [N] in 0..T-1, T)."""
    _, inverse = np.unique(np.asarray(groups), return_inverse=True)
    return inverse.ravel(), int(inverse.max()) + 1 if inverse.size else 0


def resample_weights(n_groups: int, n_resamples: int, seed: int = 0) -> np.ndarray:
    """[R, T] counts: how often each of T trajectories is drawn in each of R resamples of size T."""
    rng = np.random.default_rng(seed)
    return rng.multinomial(n_groups, np.full(n_groups, 1.0 / n_groups), size=n_resamples).astype(float)


def _group_sums(index: np.ndarray, n_groups: int, values: np.ndarray) -> np.ndarray:
    """values [N, K] -> [T, K] sums per trajectory."""
    out = np.zeros((n_groups, values.shape[1]))
    np.add.at(out, index, values)
    return out


def weighted_auroc(labels: np.ndarray, scores: np.ndarray, index: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """AUROC (ties count 1/2) of `scores` for `labels` [N] under each resample's weights [R, T] -> [R];
    nan where a resample lacks a class."""
    y = np.asarray(labels).astype(bool).ravel()
    uniq, level = np.unique(np.asarray(scores, dtype=float).ravel(), return_inverse=True)
    t = weights.shape[1]
    pos = np.zeros((t, len(uniq)))
    neg = np.zeros((t, len(uniq)))
    np.add.at(pos, (index[y], level[y]), 1.0)
    np.add.at(neg, (index[~y], level[~y]), 1.0)
    p, n = weights @ pos, weights @ neg  # [R, U] weighted counts per score level
    below = np.cumsum(n, axis=1) - n
    wins = (p * (below + 0.5 * n)).sum(axis=1)
    total = p.sum(axis=1) * n.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, wins / np.where(total > 0, total, 1.0), np.nan)


def weighted_binary(labels: np.ndarray, predicted: np.ndarray, index: np.ndarray,
                    weights: np.ndarray) -> dict[str, np.ndarray]:
    """accuracy, balanced accuracy, precision, recall of hard predictions per resample -> {name: [R]}."""
    y = np.asarray(labels).astype(bool).ravel()
    p = np.asarray(predicted).astype(bool).ravel()
    cells = np.stack([y & p, ~y & ~p, ~y & p, y & ~p], axis=1).astype(float)
    tp, tn, fp, fn = (weights @ _group_sums(index, weights.shape[1], cells)).T
    with np.errstate(invalid="ignore", divide="ignore"):
        tpr, tnr = tp / (tp + fn), tn / (tn + fp)
        return {"accuracy": (tp + tn) / (tp + tn + fp + fn),
                "balanced_accuracy": np.nanmean(np.stack([tpr, tnr]), axis=0),
                "precision": tp / (tp + fp), "recall": tpr}


def weighted_ece(labels: np.ndarray, probs: np.ndarray, index: np.ndarray, weights: np.ndarray,
                 bins: int = 10) -> np.ndarray:
    """Expected calibration error (equal-width bins, as `metrics.expected_calibration_error`) -> [R]."""
    y = np.asarray(labels, dtype=float).ravel()
    pr = np.clip(np.asarray(probs, dtype=float).ravel(), 0.0, 1.0)
    which = np.minimum((pr * bins).astype(int), bins - 1)
    onehot = np.eye(bins)[which]  # [N, B]
    sums = _group_sums(index, weights.shape[1], np.concatenate([onehot, onehot * pr[:, None], onehot * y[:, None]], 1))
    count, psum, ysum = np.split(weights @ sums, 3, axis=1)
    return np.abs(psum - ysum).sum(axis=1) / count.sum(axis=1)


def weighted_rate(success: np.ndarray, index: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Fraction of True in `success` [N] per resample -> [R]."""
    s = np.asarray(success, dtype=float).ravel()[:, None]
    sums = weights @ _group_sums(index, weights.shape[1], np.concatenate([s, np.ones_like(s)], 1))
    return sums[:, 0] / sums[:, 1]


def interval(samples: np.ndarray, level: float = LEVEL) -> list[float]:
    """Percentile interval [lo, hi] of bootstrap samples (nan resamples ignored)."""
    s = np.asarray(samples, dtype=float)
    s = s[np.isfinite(s)]
    if not s.size:
        return [float("nan"), float("nan")]
    lo, hi = np.quantile(s, [(1 - level) / 2, (1 + level) / 2])
    return [float(lo), float(hi)]


class TrajectoryBootstrap:
    """Shared resamples of one labelled sample set, so CIs of different scores are paired.

    `labels` [N] bool, `groups` [N] trajectory id per sample."""

    def __init__(self, labels: np.ndarray, groups: np.ndarray, n_resamples: int = 1000, seed: int = 0,
                 level: float = LEVEL):
        self.labels = np.asarray(labels).astype(bool).ravel()
        self.index, n_groups = trajectory_index(groups)
        if len(self.index) != len(self.labels):
            raise ValueError(f"{len(self.labels)} labels but {len(self.index)} trajectory ids")
        self.weights = resample_weights(n_groups, n_resamples, seed)
        self.level = level
        self.n_groups = n_groups

    def auroc(self, scores: np.ndarray) -> np.ndarray:
        return weighted_auroc(self.labels, scores, self.index, self.weights)

    def binary(self, predicted: np.ndarray) -> dict[str, np.ndarray]:
        return weighted_binary(self.labels, predicted, self.index, self.weights)

    def ece(self, probs: np.ndarray) -> np.ndarray:
        return weighted_ece(self.labels, probs, self.index, self.weights)

    def intervals(self, samples: dict[str, np.ndarray]) -> dict[str, list[float]]:
        return {k: interval(v, self.level) for k, v in samples.items()}

    def paired(self, a: np.ndarray, b: np.ndarray, point: float) -> dict[str, Any]:
        """Difference a - b of two statistics' samples on these resamples, with its interval."""
        return {"difference": float(point), "ci": interval(np.asarray(a) - np.asarray(b), self.level)}
