"""Where a task's reliability labels come from, and whether two inputs the planner could add help.

On the held-out windows (labelled with the classifier's dynamics, as `rope-planning evaluate
classifier` labels them) it measures:

1. the classifier's logit stacked with the window step (0: from the true state; 1, 2: chained) and
   the ensemble disagreement, by a small MLP fit with 5-fold cross-validation grouped by
   trajectory: does knowing how many steps a transition is from the true state help?
2. with `--free-unseen DIR --skip N`: a classifier of the same preset trained on the free-space
   trajectories N.. of DIR (ones the dynamics never saw; its first N are the dynamics' own training
   set), scored against the shipped one per clearance bin of the held-out transitions: can
   cheap free-space data teach the dynamics' free-space error? With `--free-heldout DIR` both are
   also scored on held-out free-space windows, where neither sees an obstacle (the signed-distance
   inputs sit at their 0.2 m cap), so the comparison is not confounded by obstacle inputs the
   free-trained classifier never saw.

    python scripts/experiments/trust_diagnostics.py data/models/dual/classifier \\
        --dynamics data/models/dual/dynamics --data runs/models2/dual/heldout_cluttered \\
        --free-unseen runs/models/dual/free4000 --skip 1000 --json F

AUROCs get trajectory-bootstrap 95 % intervals; differences are paired on the same resamples.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

from experiment_cli import parser, run_and_print  # this folder is on sys.path (experiment_cli.py says why)
from rope_planning.data import load_dataset
from rope_planning.errors import RopePlanningError
from rope_planning.learning.bootstrap import TrajectoryBootstrap, interval
from rope_planning.learning.classifier_evaluation import (CLEARANCE_BINS_M, classifier_probabilities,
                                                          true_clearance)
from rope_planning.learning.classifier_training import train_classifier
from rope_planning.learning.metrics import auroc
from rope_planning.learning.reliability_labels import LabeledTransitions, label_transitions
from rope_planning.learning.stacked_auroc import stacked_window_step
from rope_planning.models import load_classifier, load_dynamics


def paired_auroc(label: np.ndarray, trajectory: np.ndarray, ref: np.ndarray, other: np.ndarray,
                 resamples: int) -> dict:
    """AUROC of `other` with its CI and its paired difference to `ref`, on the same resamples."""
    boot = TrajectoryBootstrap(label, trajectory, resamples)
    a, b = boot.auroc(ref), boot.auroc(other)
    point = auroc(label, other)
    return {"n": int(len(label)), "shipped_auroc": auroc(label, ref), "free_trained_auroc": point,
            "free_trained_auroc_ci": interval(b),
            "free_trained_minus_shipped": boot.paired(b, a, point - auroc(label, ref))}


def free_trained(shipped, dynamics, free_dir: Path, skip: int, lt: LabeledTransitions, probs: np.ndarray,
                 resamples: int, free_heldout: Path | None = None) -> dict:
    """The shipped preset trained on free trajectories `skip`.. of `free_dir`, per clearance bin."""
    free = load_dataset(free_dir)
    if not 0 <= skip < len(free):
        raise RopePlanningError(f"--skip {skip} leaves no trajectory of {free_dir} ({len(free)} in all)")
    clf, _, stats = train_classifier(dynamics, free.subset(np.arange(skip, len(free))), shipped.config,
                                     progress=False)
    other, _ = classifier_probabilities(clf, lt)
    c = true_clearance(dynamics.task, lt)
    out = {"trajectories": len(free) - skip, "labelled": stats["labelled"],
           "positive_fraction": stats["positive_fraction"], "bins": {}}
    masks = {"all": np.ones(len(lt), bool), **{n: (c >= lo) & (c < hi) for lo, hi, n in CLEARANCE_BINS_M}}
    for name, m in masks.items():
        out["bins"][name] = paired_auroc(lt.label[m], lt.trajectory[m], probs[m], other[m], resamples)
    if free_heldout is not None:
        ft = label_transitions(dynamics, load_dataset(free_heldout), shipped.threshold, shipped.config.start_threshold,
                               int(lt.step.max()) + 1)
        out["free_heldout"] = paired_auroc(ft.label, ft.trajectory, classifier_probabilities(shipped, ft)[0],
                                           classifier_probabilities(clf, ft)[0], resamples)
    return out


def figures(args: argparse.Namespace) -> dict:
    dyn = load_dynamics(args.dynamics)
    clf = load_classifier(args.classifier, dyn.task, dyn)
    lt = label_transitions(dyn, load_dataset(args.data), clf.threshold, clf.config.start_threshold,
                           args.label_horizon)
    probs, _ = classifier_probabilities(clf, lt)
    fig = {"task": dyn.task.name, "transitions": len(lt), "label_threshold_m": clf.threshold,
           "window_step": stacked_window_step(lt, probs, args.bootstrap)}
    if args.free_unseen:
        fig["free_trained"] = free_trained(clf, dyn, args.free_unseen, args.skip, lt, probs, args.bootstrap,
                                            args.free_heldout)
    return fig


def main() -> int:
    p = parser(__doc__)
    p.add_argument("--free-unseen", type=Path, help="free-space dataset whose trajectories from --skip on the "
                                                    "dynamics never saw")
    p.add_argument("--skip", type=int, default=0)
    p.add_argument("--free-heldout", type=Path, help="held-out free-space dataset to score both classifiers on")
    args = p.parse_args()
    torch.set_num_threads(1)
    return run_and_print("trust_diagnostics", lambda: figures(args), args.json)

if __name__ == "__main__":
    sys.exit(main())
