"""Paired comparison of reliability classifiers on the same held-out windows.

Every classifier is scored on the windows labelled once with one dynamics model, and the AUROC of
each, of the ensemble disagreement, and each classifier minus the first (the reference) get 95 %
intervals from the same trajectory-bootstrap resamples, so the differences are paired:

    python scripts/experiments/compare_classifiers.py data/models/dual/classifier /tmp/clf3000 \
        --dynamics runs/models2/dual/runs/dynamics --data runs/models/dual/heldout_cluttered \
        --label-horizon 3 --start-threshold 0.04

All classifiers must share the task and label threshold (the labels depend on it). Prints a
markdown table; `--json F` writes the figures.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


from rope_planning.atomic_files import atomic_write_text
from rope_planning.data import load_dataset
from rope_planning.errors import RopePlanningError
from rope_planning.learning.bootstrap import TrajectoryBootstrap, interval
from rope_planning.learning.classifier_evaluation import classifier_probabilities
from rope_planning.learning.metrics import auroc
from rope_planning.learning.reliability_labels import label_transitions
from rope_planning.models import load_classifier, load_dynamics


def compare(runs: list[Path], dynamics: Path, data: Path, label_horizon: int, start_threshold: float | None,
            resamples: int) -> dict:
    dyn = load_dynamics(dynamics)
    classifiers = [load_classifier(r, dyn.task, dyn) for r in runs]
    thresholds = {c.threshold for c in classifiers}
    if len(thresholds) != 1:
        raise RopePlanningError(f"the classifiers were trained for different label thresholds {sorted(thresholds)}")
    threshold = thresholds.pop()
    lt = label_transitions(dyn, load_dataset(data), threshold, start_threshold, label_horizon)
    boot = TrajectoryBootstrap(lt.label, lt.trajectory, resamples)
    dis_score = -lt.disagreement
    dis = boot.auroc(dis_score)
    rows, ref = [], None
    for run, clf in zip(runs, classifiers):
        probs, _ = classifier_probabilities(clf, lt)
        samples, point = boot.auroc(probs), auroc(lt.label, probs)
        if ref is None:
            ref = (samples, point)
        rows.append({"run": str(run), "auroc": point, "auroc_ci": interval(samples),
                     "minus_disagreement": boot.paired(samples, dis, point - auroc(lt.label, dis_score)),
                     "minus_reference": boot.paired(samples, ref[0], point - ref[1])})
    return {"task": dyn.task.name, "transitions": int(len(lt.label)), "trajectories": boot.n_groups,
            "label_threshold_m": threshold, "label_horizon": label_horizon, "resamples": resamples,
            "disagreement_auroc": auroc(lt.label, dis_score), "disagreement_auroc_ci": interval(dis),
            "classifiers": rows}


def markdown(fig: dict) -> str:
    def ci(pair: list[float]) -> str:
        return f"[{pair[0]:+.3f}, {pair[1]:+.3f}]"
    lines = [f"{fig['task']}: {fig['transitions']} held-out transitions of {fig['trajectories']} trajectories; "
             f"disagreement AUROC {fig['disagreement_auroc']:.3f}",
             "", "| classifier | AUROC [95 % CI] | minus disagreement | minus the first |", "|---|---|---|---|"]
    for r in fig["classifiers"]:
        lo, hi = r["auroc_ci"]
        d, m = r["minus_disagreement"], r["minus_reference"]
        lines.append(f"| {r['run']} | {r['auroc']:.3f} [{lo:.3f}, {hi:.3f}] | {d['difference']:+.3f} {ci(d['ci'])} "
                     f"| {m['difference']:+.3f} {ci(m['ci'])} |")
    return "\n".join(lines)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+", type=Path, help="classifier runs; the first is the reference")
    p.add_argument("--dynamics", required=True, type=Path, help="the dynamics run that labels the windows")
    p.add_argument("--data", required=True, type=Path, help="held-out cluttered dataset")
    p.add_argument("--label-horizon", type=int, default=3)
    p.add_argument("--start-threshold", type=float, help="m; default: the label threshold")
    p.add_argument("--bootstrap", type=int, default=1000, help="trajectory-bootstrap resamples")
    p.add_argument("--json", type=Path)
    args = p.parse_args()
    try:
        fig = compare(args.runs, args.dynamics, args.data, args.label_horizon, args.start_threshold, args.bootstrap)
    except (RopePlanningError, FileNotFoundError, ValueError) as e:
        print(f"compare_classifiers: {e}", file=sys.stderr)
        return 2
    print(markdown(fig))
    if args.json:
        atomic_write_text(args.json, json.dumps(fig, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
