"""Training of the reliability classifier on labelled constrained transitions."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from rope_planning.data.dataset import Dataset
from rope_planning.errors import RopePlanningError
from rope_planning.learning.calibration import calibrate
from rope_planning.learning.reliability_labels import LabeledTransitions, balance, label_transitions
from rope_planning.learning.training import FitReport, FitResult, fit, prepare_run_dir
from rope_planning.learning.trajectories import split_indices
from rope_planning.models.classifier import LearnedClassifier
from rope_planning.models.config import DEFAULT_THRESHOLDS, ClassifierConfig, config_to_dict

FEATURE_CHUNK = 4096


def label_threshold(config: ClassifierConfig, task_name: str) -> float:
    if config.threshold is not None:
        return float(config.threshold)
    if task_name not in DEFAULT_THRESHOLDS:
        raise RopePlanningError(f"no default label threshold for task {task_name!r}: set threshold=...")
    return DEFAULT_THRESHOLDS[task_name]


def encode(clf: LearnedClassifier, lt: LabeledTransitions) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Classifier inputs of labelled transitions -> (vector [N, F], voxels [N, 3, X, Y, Z] uint8 or None)."""
    vecs, grids = [], []
    for i in range(0, len(lt), FEATURE_CHUNK):
        sl = slice(i, i + FEATURE_CHUNK)
        v, g = clf.features(lt.states[sl], lt.actions[sl], lt.predicted[sl], lt.obstacles[sl], lt.disagreement[sl])
        vecs.append(v)
        if g is not None:
            grids.append(g.astype(np.uint8))
    vec = torch.from_numpy(np.concatenate(vecs)) if vecs else torch.zeros(0, clf.vector_dim)
    return vec, (torch.from_numpy(np.concatenate(grids)) if grids else None)


def log_error_target(lt: LabeledTransitions, threshold: float) -> torch.Tensor:
    """The auxiliary regression target log10(error / threshold), clipped to [-2, 1]: [N] float32."""
    return torch.from_numpy(np.clip(np.log10(np.maximum(lt.error, 1e-9) / threshold), -2.0, 1.0).astype(np.float32))


def bce_loss(clf: LearnedClassifier, vec: torch.Tensor, grid: torch.Tensor | None, labels: torch.Tensor,
             pos_weight: float, log_error: torch.Tensor | None = None, error_weight: float = 0.0) -> Any:
    """Mean over members of the weighted BCE, plus `error_weight` x the MSE of the log-error output."""
    def loss(idx: np.ndarray) -> torch.Tensor:
        g = grid[idx].float() if grid is not None else None
        out = clf.net.member_outputs(vec[idx], g)
        logits = out[..., 0]
        total = torch.nn.functional.binary_cross_entropy_with_logits(
            logits, labels[idx].expand_as(logits), pos_weight=torch.tensor(pos_weight, device=logits.device))
        if error_weight > 0 and log_error is not None:
            total = total + error_weight * ((out[..., 1] - log_error[idx]) ** 2).mean()
        return total
    return loss


def train_classifier(dynamics: Any, data: Dataset, config: ClassifierConfig, out: str | Path | None = None,
                     sources: dict[str, str] | None = None, progress: bool = True, device: str = "cpu"
                     ) -> tuple[LearnedClassifier, FitResult, dict[str, Any]]:
    """Label `data` with `dynamics`, balance the training split, train on torch `device`, fit Platt
    scaling on the validation trajectories (`config.calibrate`); with `out`, write the run dir.

    Returns (classifier, fit result, label statistics)."""
    if dynamics.task_name != data.task.name:
        raise RopePlanningError(f"dynamics model is for task {dynamics.task_name!r}, data for {data.task.name!r}")
    torch.manual_seed(config.train.seed)
    threshold = label_threshold(config, data.task.name)
    clf = LearnedClassifier(data.task, config, threshold, data.dataset_id)
    labelled = label_transitions(dynamics, data, threshold, config.start_threshold, config.label_horizon)
    train_traj, val_traj = split_indices(len(data), config.train.val_fraction, config.train.seed)
    rng = np.random.default_rng(config.train.seed)
    train = labelled.of_trajectories(train_traj)
    if config.downsample:
        train = train.subset(balance(train.label, rng, config.max_examples))
    elif config.max_examples and len(train) > config.max_examples:
        train = train.subset(np.sort(rng.choice(len(train), config.max_examples, replace=False)))
    val = labelled.of_trajectories(val_traj)
    if len(np.unique(train.label)) < 2:
        raise RopePlanningError(f"all {len(train)} training transitions have the same label at threshold "
                                f"{threshold} m: collect more constrained data or change threshold")
    stats = {"threshold": threshold, "labelled": len(labelled), "positive_fraction": float(labelled.label.mean()),
             "train_examples": len(train), "val_examples": len(val),
             "dynamics_dataset_id": getattr(dynamics, "dataset_id", ""),
             "dynamics_sha256": getattr(dynamics, "checksum", None), **(sources or {})}
    tv, tg = encode(clf, train)
    vv, vg = encode(clf, val)
    clf.net.norm.fit(tv.numpy())
    ty = torch.from_numpy(train.label.astype(np.float32))
    vy = torch.from_numpy(val.label.astype(np.float32))
    pos_weight = float((1 - ty).sum() / ty.sum().clamp(min=1))
    clf.to(device)
    te, ve = log_error_target(train, threshold), log_error_target(val, threshold)
    tv, vv, ty, vy, te, ve = (t.to(device) for t in (tv, vv, ty, vy, te, ve))
    tg, vg = (None if g is None else g.to(device) for g in (tg, vg))
    run = None
    if out is not None:
        run = prepare_run_dir(out, config_to_dict(config), {
            "dataset_id": data.dataset_id, "task": data.task.name, **stats, "val_trajectories": val_traj.tolist()})
    ew = config.error_weight
    result = fit(clf.net, bce_loss(clf, tv, tg, ty, pos_weight, te, ew), len(ty), len(vy), config.train,
                 val_loss_fn=bce_loss(clf, vv, vg, vy, pos_weight, ve, ew) if len(vy) else None,
                 report=FitReport(f"classifier ({config.encoder})", run / "metrics.jsonl" if run else None, progress))
    if config.calibrate and len(vy) and len(torch.unique(vy)) == 2:
        clf.net.eval()
        with torch.no_grad():
            val_logits = clf.net(vv, vg.float() if vg is not None else None).cpu().numpy()
        stats["calibration"] = calibrate(clf, val_logits, vy.cpu().numpy())
    clf.meta = {"extra": {"val_trajectories": val_traj.tolist()}}
    clf.dynamics = dynamics
    if run is not None:
        clf.save(run, extra={**stats, "val_trajectories": val_traj.tolist(),
                             "train_seconds": round(result.seconds, 2), "best_epoch": result.best_epoch})
    return clf, result, stats
