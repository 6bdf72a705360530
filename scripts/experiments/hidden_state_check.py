"""How much of a transition's outcome the observed state (positions only) does not determine.

For every step k of every held-out trajectory the recorded actions are replayed in the simulator
(checked against the recorded states), and the same action is also executed from the recorded
positions at rest (`RopeEnv.set_state`: same observation, zero velocity). The rope distance between
the two outcomes is what the unobserved velocity alone moves the next state; it is compared with the
label threshold (on the steps whose replayed start still matches the record within `--match` m: the
record holds float32 actions, and that rounding grows in contact-rich stretches), and the rope's
speed at the start of the step (which no model input shows) is stacked with the classifier's logit
(5-fold CV grouped by trajectory) to measure what a classifier that saw it could gain on first steps,
and, on all windows, what the speed at the window's true start (the planner's tree root) adds:

    python scripts/experiments/hidden_state_check.py data/models/dual/classifier --dynamics data/models/dual/dynamics \\
        --data runs/models2/dual/heldout_cluttered --json F
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import torch

from experiment_cli import parser, run_and_print  # this folder is on sys.path (experiment_cli.py says why)
from rope_planning.data import load_dataset
from rope_planning.errors import RopePlanningError
from rope_planning.learning.classifier_evaluation import classifier_probabilities
from rope_planning.learning.metrics import auroc
from rope_planning.learning.reliability_labels import label_transitions, rope_error
from rope_planning.learning.stacked_auroc import logit, stacked
from rope_planning.models import load_classifier, load_dynamics
from rope_planning.sim.rope_env import RopeEnv


def replay(data) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """-> (rope distance [n, T] (m) between the recorded outcome and the outcome from rest, max rope
    speed [n, T] (m/s) of the replay at the start of each step, replay deviation [n, T] (m) from the
    recorded start of each step)."""
    n, task, steps = len(data), data.task, data.steps
    gap, speed, dev = np.zeros((n, steps)), np.zeros((n, steps)), np.zeros((n, steps))
    for i in range(n):
        scene = data.scenes[i]
        env, rest = RopeEnv(task, scene), RopeEnv(task, scene)
        state, _ = env.reset()
        rest.reset()
        for k in range(steps):
            dev[i, k] = float(np.abs(state - data.states[i, k]).max())
            speed[i, k] = float(env.rope.speeds(env.data).max())
            rest.set_state(data.states[i, k].astype(float))
            from_rest, *_ = rest.step(data.actions[i, k].astype(float))
            state, *_ = env.step(data.actions[i, k].astype(float))
            gap[i, k] = float(rope_error(task, from_rest, data.states[i, k + 1]))
    return gap, speed, dev


def root_speed_windows(dyn, clf, data, speed: np.ndarray, matched: np.ndarray, args: argparse.Namespace) -> dict:
    """All windows of `--label-horizon` steps: the logit stacked with the window step, then also with
    the rope speed at the window's true start (what a planner measures at its tree's root), or at the
    true state of the transition's own start (an oracle: what a perfect velocity prediction gives)."""
    lt = label_transitions(dyn, data, clf.threshold, clf.config.start_threshold, args.label_horizon)
    at = lt.window_start + lt.step
    lt = lt.subset(np.nonzero(matched[lt.trajectory, lt.window_start] & matched[lt.trajectory, at])[0])
    at = lt.window_start + lt.step
    root, own = speed[lt.trajectory, lt.window_start], speed[lt.trajectory, at]
    probs, _ = classifier_probabilities(clf, lt)
    x = np.column_stack([logit(probs), lt.step == 1, lt.step == 2, np.log10(root + 1e-6),
                         np.log10(own + 1e-6)])
    out = stacked(lt, x, {"logit": [0], "logit + window step": [0, 1, 2],
                                "logit + window step + root speed": [0, 1, 2, 3],
                                "logit + window step + true speed at the transition's start (oracle)": [0, 1, 2, 4]},
                        args.bootstrap)
    return {"transitions": int(len(lt)), "classifier_auroc": auroc(lt.label, probs), **out}


def figures(args: argparse.Namespace) -> dict:
    dyn = load_dynamics(args.dynamics)
    clf = load_classifier(args.classifier, dyn.task, dyn)
    data = load_dataset(args.data)
    if args.trajectories:
        data = data.subset(np.arange(min(args.trajectories, len(data))))
    gap, speed, dev = replay(data)
    lt = label_transitions(dyn, data, clf.threshold, None, 1)  # first steps only
    if len(lt) != gap.size or (lt.step != 0).any():
        raise RopePlanningError("expected one first-step window per recorded step")
    keep = dev[lt.trajectory, lt.window_start] < args.match
    lt = lt.subset(np.nonzero(keep)[0])
    g, v = gap[lt.trajectory, lt.window_start], speed[lt.trajectory, lt.window_start]
    probs, _ = classifier_probabilities(clf, lt)
    y = lt.label
    first = stacked(lt, np.column_stack([logit(probs), np.log10(v + 1e-6)]),
                          {"logit": [0], "logit + start speed": [0, 1]}, args.bootstrap)
    return {"task": dyn.task.name, "transitions": int(len(y)), "trajectories": len(data),
            "label_threshold_m": clf.threshold, "replay_match_m": args.match,
            "share_steps_replayed_within_match": float(keep.mean()),
            "replay_deviation_quantiles_m": dict(zip(("50", "90", "99"),
                                                     np.quantile(dev, [0.5, 0.9, 0.99]).tolist())),
            "gap_quantiles_m": dict(zip(("10", "25", "50", "75", "90"),
                                        np.quantile(g, [0.1, 0.25, 0.5, 0.75, 0.9]).tolist())),
            "share_gap_over_half_threshold": float(np.mean(g > clf.threshold / 2)),
            "share_gap_over_threshold": float(np.mean(g > clf.threshold)),
            "model_error_median_m": float(np.median(lt.error)),
            "speed_quantiles_m_s": dict(zip(("10", "50", "90"), np.quantile(v, [0.1, 0.5, 0.9]).tolist())),
            "auroc_minus_gap": auroc(y, -g), "auroc_minus_speed": auroc(y, -v),
            "classifier_auroc_first_steps": auroc(y, probs), "first_steps": first,
            "windows": root_speed_windows(dyn, clf, data, speed, dev < args.match, args)}


def main() -> int:
    p = parser(__doc__)
    p.add_argument("--trajectories", type=int, help="only the first N")
    p.add_argument("--match", type=float, default=1e-3, help="m; steps whose replayed start deviates more "
                                                              "from the record are left out")
    args = p.parse_args()
    torch.set_num_threads(1)
    return run_and_print("hidden_state_check", lambda: figures(args), args.json)


if __name__ == "__main__":
    sys.exit(main())
