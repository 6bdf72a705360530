"""Post-hoc calibration of the reliability classifier: Platt scaling z' = a z + b of the logit, fit on
the training run's validation trajectories and folded into the last layer (so the torch network and
its numpy twin give calibrated p with no extra work per query), and reliability-diagram bins.

Class weighting during training (pos_weight) shifts the logits by about log(pos_weight); the bias b
undoes that, the slope a the over/under-confidence.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from scipy.optimize import minimize

from rope_planning.learning.metrics import expected_calibration_error

BINS = 10


def _nll(params: np.ndarray, z: np.ndarray, y: np.ndarray) -> tuple[float, np.ndarray]:
    a, b = params
    t = a * z + b
    # log(1 + e^t) - y t, and its gradient, stable for large |t|
    loss = np.logaddexp(0.0, t) - y * t
    r = 1.0 / (1.0 + np.exp(-t)) - y
    return float(loss.mean()), np.array([(r * z).mean(), r.mean()])


def fit_platt(logits: np.ndarray, labels: np.ndarray) -> tuple[float, float]:
    """(a, b) minimising the mean binary cross-entropy of sigmoid(a z + b) on logits z [N], labels [N]."""
    z = np.asarray(logits, dtype=float).ravel()
    y = np.asarray(labels, dtype=float).ravel()
    if len(np.unique(y)) < 2:
        return 1.0, 0.0
    res = minimize(_nll, np.array([1.0, 0.0]), args=(z, y), jac=True, method="L-BFGS-B",
                   bounds=[(1e-3, 1e3), (-50.0, 50.0)])
    return float(res.x[0]), float(res.x[1])


def fold_platt(mlp: Any, a: float, b: float) -> None:
    """Scale the last layer's first output (the logit) of an `EnsembleMLP` in place: logit -> a * logit + b."""
    w, bias = mlp._layers[-1]
    with torch.no_grad():
        w[..., 0].mul_(a)
        bias[..., 0].mul_(a).add_(b)


def calibrate(clf: Any, val_logits: np.ndarray, val_labels: np.ndarray) -> dict[str, Any]:
    """Fit Platt scaling on validation logits [N] / labels [N], fold it into `clf.net`, set and
    return `clf.calibration` (a, b and the validation NLL / ECE before and after)."""
    z = np.asarray(val_logits, dtype=float)
    y = np.asarray(val_labels, dtype=float)
    a, b = fit_platt(z, y)
    fold_platt(clf.net.mlp, a, b)
    p0, p1 = 1 / (1 + np.exp(-z)), 1 / (1 + np.exp(-(a * z + b)))
    clf.calibration = {
        "method": "platt", "a": a, "b": b, "fit_examples": int(len(z)),
        "val_nll_before": _nll(np.array([1.0, 0.0]), z, y)[0], "val_nll_after": _nll(np.array([a, b]), z, y)[0],
        "val_ece_before": expected_calibration_error(y, p0), "val_ece_after": expected_calibration_error(y, p1)}
    return clf.calibration


def uncalibrated_logits(clf: Any, logits: np.ndarray) -> np.ndarray:
    """Undo the folded Platt scaling of `clf` (identity for an uncalibrated classifier)."""
    cal = getattr(clf, "calibration", None) or {}
    return (np.asarray(logits, dtype=float) - cal.get("b", 0.0)) / cal.get("a", 1.0)


def reliability_bins(labels: np.ndarray, probs: np.ndarray, bins: int = BINS) -> dict[str, list[float]]:
    """Equal-width bins of predicted p: edges [bins + 1], count, mean predicted p and observed
    frequency of label 1 per bin (nan where empty), as `metrics.expected_calibration_error` bins."""
    y = np.asarray(labels, dtype=float).ravel()
    p = np.clip(np.asarray(probs, dtype=float).ravel(), 0.0, 1.0)
    which = np.minimum((p * bins).astype(int), bins - 1)
    count = np.bincount(which, minlength=bins).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_p = np.bincount(which, p, bins) / count
        freq = np.bincount(which, y, bins) / count
    return {"edges": np.linspace(0, 1, bins + 1).tolist(), "count": count.tolist(),
            "mean_predicted": mean_p.tolist(), "observed": freq.tolist()}
