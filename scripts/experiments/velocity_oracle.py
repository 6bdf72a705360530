"""What a classifier that saw the rope's velocity would reach: an oracle measurement.

The state is positions only. This script replays the training and the held-out cluttered
trajectories in the simulator to recover every observed rope point's velocity at every recorded
state (replayed steps whose start deviates from the record by more than `--match` m are left out),
labels the windows with the dynamics as `rope-planning evaluate classifier` does, and trains three
MLPs of the same recipe on the classifier's own input features:

- `features`: the classifier's inputs only (the control for the recipe);
- `+ root velocity`: plus the velocity field [P, 3] at the window's true start (what a planner
  measures at its tree's root);
- `+ own velocity (oracle)`: plus the true velocity at each transition's own start (what a perfect
  velocity-predicting dynamics would hand a chained step).

Each is scored on the held-out windows with trajectory-bootstrap CIs, paired against the control:

    python scripts/experiments/velocity_oracle.py data/models/dual/classifier --dynamics data/models/dual/dynamics \\
        --train-data runs/models/dual/cluttered1500 --data runs/models2/dual/heldout_cluttered --json F
"""

from __future__ import annotations

import argparse
import functools
import multiprocessing
from pathlib import Path

import numpy as np
import torch

from experiment_cli import parser, run_and_print  # this folder is on sys.path (experiment_cli.py says why)
from rope_planning.data import load_dataset
from rope_planning.learning.bootstrap import TrajectoryBootstrap, interval
from rope_planning.learning.classifier_evaluation import classifier_probabilities
from rope_planning.learning.classifier_training import encode
from rope_planning.learning.metrics import auroc
from rope_planning.learning.reliability_labels import LabeledTransitions, label_transitions
from rope_planning.models import load_classifier, load_dynamics
from rope_planning.sim.rope_env import RopeEnv


def point_velocities(env: RopeEnv) -> np.ndarray:
    """[P, 3] linear velocity (m/s, world frame) of the task's observed rope points."""
    return env.rope.velocities(env.data)[:: env.rope.k]


@functools.lru_cache(maxsize=2)
def _dataset(directory: str):
    return load_dataset(directory, validate=False)


def _replay_one(job: tuple[str, int]) -> tuple[int, np.ndarray, np.ndarray]:
    directory, i = job
    data = _dataset(directory)
    env = RopeEnv(data.task, data.scenes[i])
    state, _ = env.reset()
    vel, dev = [], []
    for k in range(data.steps + 1):
        vel.append(point_velocities(env))
        dev.append(float(np.abs(state - data.states[i, k]).max()))
        if k < data.steps:
            state, *_ = env.step(data.actions[i, k].astype(float))
    return i, np.array(vel, np.float32), np.array(dev)


def replay_velocities(directory: Path, n: int, workers: int) -> tuple[np.ndarray, np.ndarray]:
    """-> (velocities [n, T+1, P, 3] m/s, replay deviation from the record [n, T+1] m)."""
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        parts = sorted(pool.imap_unordered(_replay_one, [(str(directory), i) for i in range(n)], chunksize=4))
    return np.stack([p[1] for p in parts]), np.stack([p[2] for p in parts])


def inputs(clf, lt: LabeledTransitions, vel: np.ndarray, dev: np.ndarray, match: float
           ) -> tuple[LabeledTransitions, dict[str, np.ndarray]]:
    """Windows whose root and own start replay within `match`, and the three input sets [N, F]."""
    own = lt.window_start + lt.step
    keep = np.nonzero((dev[lt.trajectory, lt.window_start] < match) & (dev[lt.trajectory, own] < match))[0]
    lt = lt.subset(keep)
    own = lt.window_start + lt.step
    base = encode(clf, lt)[0].numpy().astype(np.float64)
    root_v = vel[lt.trajectory, lt.window_start].reshape(len(lt), -1)
    own_v = vel[lt.trajectory, own].reshape(len(lt), -1)
    return lt, {"features": base, "+ root velocity": np.hstack([base, root_v]),
                "+ own velocity (oracle)": np.hstack([base, own_v])}


def train_mlp(x: np.ndarray, y: np.ndarray, trajectory: np.ndarray, seed: int = 0, epochs: int = 60,
              patience: int = 6) -> tuple[torch.nn.Module, np.ndarray, np.ndarray]:
    """2 x 128 MLP, class-weighted BCE, early stopping on 20 % of the trajectories.
    Returns (net, input mean, input std)."""
    rng = np.random.default_rng(seed)
    groups = np.unique(trajectory)
    val_groups = rng.choice(groups, max(1, len(groups) // 5), replace=False)
    val = np.isin(trajectory, val_groups)
    mu, sd = x[~val].mean(0), x[~val].std(0) + 1e-6
    xt = torch.tensor((x - mu) / sd, dtype=torch.float32)
    yt = torch.tensor(y, dtype=torch.float32)
    torch.manual_seed(seed)
    net = torch.nn.Sequential(torch.nn.Linear(x.shape[1], 128), torch.nn.ReLU(), torch.nn.Linear(128, 128),
                              torch.nn.ReLU(), torch.nn.Linear(128, 1))
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    pos_weight = torch.tensor(max((~y[~val]).sum(), 1) / max(y[~val].sum(), 1))
    loss_fn = torch.nn.BCEWithLogitsLoss(pos_weight=pos_weight)
    train_idx, val_idx = np.nonzero(~val)[0], np.nonzero(val)[0]
    best, best_state, bad = np.inf, None, 0
    for _ in range(epochs):
        net.train()
        for b in np.array_split(rng.permutation(train_idx), max(1, len(train_idx) // 256)):
            opt.zero_grad()
            loss_fn(net(xt[b])[:, 0], yt[b]).backward()
            opt.step()
        net.eval()
        with torch.no_grad():
            v = float(loss_fn(net(xt[val_idx])[:, 0], yt[val_idx]))
        if v < best - 1e-4:
            best, best_state, bad = v, {k: t.clone() for k, t in net.state_dict().items()}, 0
        else:
            bad += 1
            if bad >= patience:
                break
    net.load_state_dict(best_state)
    return net, mu, sd


def scores(net: torch.nn.Module, mu: np.ndarray, sd: np.ndarray, x: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return net(torch.tensor((x - mu) / sd, dtype=torch.float32))[:, 0].numpy()


def figures(args: argparse.Namespace) -> dict:
    dyn = load_dynamics(args.dynamics)
    clf = load_classifier(args.classifier, dyn.task, dyn)
    out: dict = {"task": dyn.task.name, "label_threshold_m": clf.threshold, "match_m": args.match}
    sets = {}
    for name, directory in (("train", args.train_data), ("heldout", args.data)):
        data = load_dataset(directory)
        if args.trajectories:
            data = data.subset(np.arange(min(args.trajectories, len(data))))
        vel, dev = replay_velocities(directory, len(data), args.workers)
        lt = label_transitions(dyn, data, clf.threshold, clf.config.start_threshold, args.label_horizon)
        sets[name] = inputs(clf, lt, vel, dev, args.match)
        out[f"{name}_transitions"] = len(sets[name][0])
        out[f"{name}_share_steps_replayed_within_match"] = float(np.mean(dev < args.match))
    (tr, xs_tr), (te, xs_te) = sets["train"], sets["heldout"]
    boot = TrajectoryBootstrap(te.label, te.trajectory, args.bootstrap)
    shipped, _ = classifier_probabilities(clf, te)
    out["shipped_classifier_auroc"] = auroc(te.label, shipped)
    chained, ref = te.step > 0, None
    for name in xs_tr:
        net, mu, sd = train_mlp(xs_tr[name], tr.label, tr.trajectory)
        s = scores(net, mu, sd, xs_te[name])
        samples, point = boot.auroc(s), auroc(te.label, s)
        ref = ref or (samples, point)
        out[name] = {"auroc": point, "auroc_ci": interval(samples),
                     "first_step_auroc": auroc(te.label[~chained], s[~chained]),
                     "chained_auroc": auroc(te.label[chained], s[chained]),
                     "minus_features": boot.paired(samples, ref[0], point - ref[1])}
        print(name, round(point, 3), flush=True)
    return out


def main() -> int:
    p = parser(__doc__)
    p.add_argument("--train-data", required=True, type=Path, help="cluttered training dataset")
    p.add_argument("--trajectories", type=int, help="only the first N of each set")
    p.add_argument("--match", type=float, default=1e-3, help="m; replayed steps deviating more are left out")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    torch.set_num_threads(1)
    return run_and_print("velocity_oracle", lambda: figures(args), args.json)


if __name__ == "__main__":
    raise SystemExit(main())
