"""Does an extra input help a reliability score? Cross-validated stacking with paired bootstrap AUROC.

A small MLP is fit on the score's logit stacked with candidate inputs, out of fold (folds grouped by
trajectory, since the transitions of one trajectory are correlated), and each column subset's AUROC
gets a trajectory-bootstrap interval and its paired difference to the first subset on the same
resamples. Used by the research experiments in scripts/experiments/ (trust_diagnostics.py,
hidden_state_check.py); docs/models.md holds their figures.
"""

from __future__ import annotations

import numpy as np
import torch

from rope_planning.learning.bootstrap import TrajectoryBootstrap, interval
from rope_planning.learning.metrics import auroc
from rope_planning.learning.reliability_labels import LabeledTransitions

FOLDS = 5


def _fit_predict(x_train: np.ndarray, y_train: np.ndarray, x_test: np.ndarray, seed: int = 0) -> np.ndarray:
    """Logits [M] of a 1 x 16 MLP fit on standardised [N, F] inputs (full-batch Adam, BCE)."""
    mu, sd = x_train.mean(0), x_train.std(0) + 1e-9
    a = torch.tensor((x_train - mu) / sd, dtype=torch.float32)
    b = torch.tensor((x_test - mu) / sd, dtype=torch.float32)
    t = torch.tensor(y_train, dtype=torch.float32)
    torch.manual_seed(seed)
    net = torch.nn.Sequential(torch.nn.Linear(a.shape[1], 16), torch.nn.ReLU(), torch.nn.Linear(16, 1))
    opt = torch.optim.Adam(net.parameters(), 1e-2)
    for _ in range(300):
        opt.zero_grad()
        torch.nn.functional.binary_cross_entropy_with_logits(net(a)[:, 0], t).backward()
        opt.step()
    with torch.no_grad():
        return net(b)[:, 0].numpy()


def logit(probs: np.ndarray) -> np.ndarray:
    """log(p / (1 - p)) of probabilities [N], clipped to [1e-6, 1] on both sides."""
    return np.log(np.clip(probs, 1e-6, 1.0) / np.clip(1.0 - probs, 1e-6, 1.0))


def cv_scores(x: np.ndarray, label: np.ndarray, trajectory: np.ndarray) -> np.ndarray:
    """Out-of-fold scores [N] of `_fit_predict` on inputs [N, F], folds grouped by trajectory."""
    folds = trajectory % FOLDS
    score = np.zeros(len(label))
    for f in range(FOLDS):
        train, test = folds != f, folds == f
        score[test] = _fit_predict(x[train], label[train], x[test])
    return score


def stacked(lt: LabeledTransitions, x: np.ndarray, variants: dict[str, list[int]], resamples: int) -> dict:
    """Cross-validated AUROC (all and chained transitions) of each column subset of `x` [N, F];
    the first variant is the reference of the paired differences."""
    boot = TrajectoryBootstrap(lt.label, lt.trajectory, resamples)
    chained = lt.step > 0
    out, ref = {}, None
    for name, cols in variants.items():
        score = cv_scores(x[:, cols], lt.label, lt.trajectory)
        samples, point = boot.auroc(score), auroc(lt.label, score)
        ref = ref or (samples, point)
        out[name] = {"auroc": point, "auroc_ci": interval(samples),
                     "chained_auroc": auroc(lt.label[chained], score[chained]) if chained.any() else None,
                     "minus_first": boot.paired(samples, ref[0], point - ref[1])}
    return out


def stacked_window_step(lt: LabeledTransitions, probs: np.ndarray, resamples: int) -> dict:
    """Cross-validated AUROC of the logit alone, + window step, + window step and disagreement."""
    x = np.column_stack([logit(probs), lt.step == 1, lt.step == 2, np.log10(lt.disagreement + 1e-12)])
    return stacked(lt, x, {"logit": [0], "logit + window step": [0, 1, 2],
                           "logit + window step + disagreement": [0, 1, 2, 3]}, resamples)
