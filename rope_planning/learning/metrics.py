"""Evaluation metrics on numpy arrays (binary labels are 0/1, scores higher = more positive)."""

from __future__ import annotations

import numpy as np
from scipy.stats import rankdata


def auroc(labels: np.ndarray, scores: np.ndarray) -> float:
    """Area under the ROC curve (Mann-Whitney U, ties count 1/2); nan when one class is absent."""
    y = np.asarray(labels).astype(bool).ravel()
    s = np.asarray(scores, dtype=float).ravel()
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = rankdata(s)
    return float((ranks[y].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def binary_metrics(labels: np.ndarray, predicted: np.ndarray) -> dict[str, float]:
    """accuracy, balanced accuracy, precision, recall (positive class = 1) of hard predictions."""
    y = np.asarray(labels).astype(bool).ravel()
    p = np.asarray(predicted).astype(bool).ravel()
    tp, tn = int((y & p).sum()), int((~y & ~p).sum())
    fp, fn = int((~y & p).sum()), int((y & ~p).sum())
    tpr = tp / (tp + fn) if tp + fn else float("nan")
    tnr = tn / (tn + fp) if tn + fp else float("nan")
    return {
        "accuracy": (tp + tn) / max(len(y), 1),
        "balanced_accuracy": float(np.nanmean([tpr, tnr])),
        "precision": tp / (tp + fp) if tp + fp else float("nan"),
        "recall": tpr,
    }


def expected_calibration_error(labels: np.ndarray, probs: np.ndarray, bins: int = 10) -> float:
    """ECE: bin-size-weighted |mean predicted probability - observed frequency| over equal-width bins."""
    y = np.asarray(labels, dtype=float).ravel()
    p = np.clip(np.asarray(probs, dtype=float).ravel(), 0.0, 1.0)
    which = np.minimum((p * bins).astype(int), bins - 1)
    ece = 0.0
    for b in range(bins):
        m = which == b
        if m.any():
            ece += m.mean() * abs(p[m].mean() - y[m].mean())
    return float(ece)


def classification_report(labels: np.ndarray, probs: np.ndarray, threshold: float = 0.5) -> dict[str, float]:
    """All classifier figures from probabilities: hard metrics at `threshold`, AUROC, ECE."""
    out = binary_metrics(labels, np.asarray(probs) > threshold)
    out["auroc"] = auroc(labels, probs)
    out["ece"] = expected_calibration_error(labels, probs)
    out["positive_fraction"] = float(np.mean(labels))
    out["n"] = int(np.size(labels))
    return out


def gaussian_nll(errors: np.ndarray, variances: np.ndarray, min_variance: float = 1e-10) -> float:
    """Mean per-coordinate negative log-likelihood (nats) of errors under N(0, variance)."""
    v = np.maximum(np.asarray(variances, dtype=float), min_variance)
    e = np.asarray(errors, dtype=float)
    return float(np.mean(0.5 * (np.log(2 * np.pi * v) + e ** 2 / v)))


def sigma_coverage(errors: np.ndarray, variances: np.ndarray, k: float) -> float:
    """Fraction of coordinates with |error| <= k predicted sigma (0.683 / 0.954 for k = 1 / 2 if calibrated)."""
    sigma = np.sqrt(np.maximum(np.asarray(variances, dtype=float), 0.0))
    return float(np.mean(np.abs(errors) <= k * sigma))
