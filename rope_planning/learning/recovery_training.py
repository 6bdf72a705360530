"""Recovery labels from constrained trajectories, training, and the escape-rate evaluation on held-out
stuck states (the choosers and statistics live in `recovery_evaluation`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from rope_planning.data.dataset import Dataset
from rope_planning.errors import RopePlanningError
from rope_planning.learning.dynamics_evaluation import held_out
from rope_planning.learning.metrics import auroc
from rope_planning.learning.recovery_evaluation import CHOOSERS, EscapeOptions, RecoveryLabeller, timed_escape_figures
from rope_planning.learning.recovery_labels import WorldCache, true_recovery_probability
from rope_planning.learning.training import FitReport, FitResult, fit, prepare_run_dir
from rope_planning.learning.trajectories import split_indices
from rope_planning.models.config import RecoveryModelConfig, config_to_dict
from rope_planning.models.recovery import LearnedRecovery
from rope_planning.sim import RopeEnv
from rope_planning.tasks.feasibility import sample_valid_actions


@dataclass
class RecoveryExamples:
    """Stuck states [N, S], the data's actions from them [N, A], target = recovery probability of
    the true next state [N], trajectory index [N], and the probability of every state [M, T+1]."""

    states: np.ndarray
    actions: np.ndarray
    target: np.ndarray
    trajectory: np.ndarray
    obstacles: list[list[Any]]
    state_probability: np.ndarray

    def __len__(self) -> int:
        return len(self.target)


def recovery_examples(dynamics: Any, classifier: Any, data: Dataset, n_samples: int, seed: int,
                      stuck_threshold: float = 0.0, extra_actions: int = 0, progress: bool = False
                      ) -> RecoveryExamples:
    """Label every state of `data` with its recovery probability; examples start in stuck states
    (probability <= `stuck_threshold`): the data's action from there, and `extra_actions` more
    valid random actions executed in the simulator, each with the probability of its next state."""
    rng = np.random.default_rng(seed)
    worlds = WorldCache()
    m, t1 = data.states.shape[:2]
    prob = np.zeros((m, t1))
    for i in tqdm(range(m), desc="recovery labels", unit="traj", disable=not progress, leave=False):
        obs = data.scenes[i].obstacles
        prob[i] = true_recovery_probability(dynamics, classifier, data.task, data.states[i], obs, rng,
                                            n_samples, worlds)
    traj, step = np.nonzero(prob[:, :-1] <= stuck_threshold)
    ex = RecoveryExamples(data.states[traj, step], data.actions[traj, step], prob[traj, step + 1], traj,
                          [data.scenes[i].obstacles for i in traj], prob)
    if extra_actions and len(ex):
        label = RecoveryLabeller(dynamics, classifier, data.task, n_samples, worlds)
        ex = _with_simulated_actions(ex, label, data, extra_actions, rng, progress)
    return ex


def _with_simulated_actions(ex: RecoveryExamples, label: RecoveryLabeller, data: Dataset, k: int,
                            rng: np.random.Generator, progress: bool = False) -> RecoveryExamples:
    task, worlds = data.task, label.worlds
    envs: dict[int, RopeEnv] = {}
    states, actions, nexts, trajs = [], [], [], []
    for s, ti in tqdm(zip(ex.states, ex.trajectory), total=len(ex), desc=f"recovery: {k} simulated actions",
                      unit="state", disable=not progress, leave=False):
        scene = data.scenes[ti]
        env = envs.setdefault(int(ti), RopeEnv(task, scene))
        for a in sample_valid_actions(task, s.astype(float), rng, k, worlds(scene.obstacles)):
            env.set_state(s.astype(float))
            nxt, _, _, _, info = env.step(a)
            if info["stable"]:
                states.append(s)
                actions.append(a)
                nexts.append(nxt)
                trajs.append(ti)
    if not states:
        return ex
    obs = [data.scenes[t].obstacles for t in trajs]
    target = label(np.asarray(nexts), obs, rng)
    return RecoveryExamples(np.concatenate([ex.states, np.asarray(states, np.float32)]),
                            np.concatenate([ex.actions, np.asarray(actions, np.float32)]),
                            np.concatenate([ex.target, target]), np.concatenate([ex.trajectory, trajs]),
                            ex.obstacles + obs, ex.state_probability)


def weighted_bce(model: LearnedRecovery, x: torch.Tensor, y: torch.Tensor, pos_weight: float) -> Any:
    w = torch.where(y > 0, torch.tensor(pos_weight, device=y.device), torch.tensor(1.0, device=y.device))

    def loss(idx: np.ndarray) -> torch.Tensor:
        return torch.nn.functional.binary_cross_entropy_with_logits(model.net(x[idx]), y[idx], weight=w[idx])
    return loss


def train_recovery(dynamics: Any, classifier: Any, data: Dataset, config: RecoveryModelConfig,
                   out: str | Path | None = None, sources: dict[str, str] | None = None, progress: bool = True,
                   device: str = "cpu") -> tuple[LearnedRecovery, FitResult, dict[str, Any]]:
    """Label `data`, train on stuck-state examples of the training trajectories on torch `device`;
    returns statistics."""
    torch.manual_seed(config.train.seed)
    model = LearnedRecovery(data.task, config, data.dataset_id)
    if config.max_trajectories and len(data) > config.max_trajectories:
        data = data.subset(np.arange(config.max_trajectories))
    ex = recovery_examples(dynamics, classifier, data, config.n_samples, config.train.seed,
                           config.stuck_threshold, config.extra_actions, progress)
    train_traj, val_traj = split_indices(len(data), config.train.val_fraction, config.train.seed)
    tr = np.isin(ex.trajectory, train_traj)
    if tr.sum() < 2:
        raise RopePlanningError(f"only {int(tr.sum())} stuck states in the training trajectories: the classifier "
                                "rarely rejects every sampled action here; collect more constrained data")
    x = torch.from_numpy(model.features(ex.states, ex.actions, ex.obstacles))
    y = torch.from_numpy(ex.target.astype(np.float32))
    model.net.norm.fit(x[tr].numpy())
    n_pos = int((y[tr] > 0).sum())
    pos_weight = config.positive_weight or max(1.0, (int(tr.sum()) - n_pos) / max(n_pos, 1))
    stuck = float((ex.state_probability <= config.stuck_threshold).mean())
    stats = {"states": int(ex.state_probability.size), "stuck_fraction": stuck,
             "examples": len(ex), "train_examples": int(tr.sum()), "positive_fraction": float((y > 0).float().mean()),
             "positive_weight": pos_weight, "dynamics_sha256": getattr(dynamics, "checksum", None),
             "classifier_sha256": getattr(classifier, "checksum", None), **(sources or {})}
    run = None
    if out is not None:
        run = prepare_run_dir(out, config_to_dict(config), {
            "dataset_id": data.dataset_id, "task": data.task.name, **stats, "val_trajectories": val_traj.tolist()})
    ti, vi = np.nonzero(tr)[0], np.nonzero(~tr)[0]
    model.to(device)
    x, y = x.to(device), y.to(device)
    result = fit(model.net, weighted_bce(model, x[ti], y[ti], pos_weight), len(ti), len(vi), config.train,
                 val_loss_fn=weighted_bce(model, x[vi], y[vi], pos_weight) if len(vi) else None,
                 report=FitReport("recovery", run / "metrics.jsonl" if run else None, progress))
    model.meta = {"extra": {"val_trajectories": val_traj.tolist()}}
    if run is not None:
        model.save(run, extra={**stats, "val_trajectories": val_traj.tolist(),
                               "train_seconds": round(result.seconds, 2), "best_epoch": result.best_epoch})
    return model, result, stats


def held_out_stuck_states(model: LearnedRecovery, dynamics: Any, classifier: Any, data: Dataset,
                          max_states: int = 100, seed: int = 0, progress: bool = False
                          ) -> tuple[RecoveryExamples, np.ndarray, Dataset, bool]:
    """Label the trajectories of `data` the model did not train on; returns (stuck-state examples,
    indices of `max_states` of them drawn with `seed`, those trajectories, whether `data` was the
    training set). Depends on the model only through its config and validation split."""
    data_eval, was_training = held_out(model, data)
    ex = recovery_examples(dynamics, classifier, data_eval, model.config.n_samples, seed + 1,
                           model.config.stuck_threshold, progress=progress)
    order = np.random.default_rng(seed).permutation(len(ex))[:max_states]
    return ex, order, data_eval, was_training


def evaluate_recovery(model: LearnedRecovery, dynamics: Any, classifier: Any, data: Dataset,
                      max_states: int = 100, seed: int = 0, model_based: bool = True, progress: bool = False
                      ) -> dict[str, Any]:
    """On held-out stuck states: fraction escaped (true next state not stuck) in one simulated action
    chosen by the network (best of `n_samples` valid actions), by one random valid action and, with
    `model_based`, by the dynamics + classifier alone; bootstrap CIs, ratios and exact one-sided
    McNemar p-values against random (see `recovery_evaluation`). `progress`: bars (stderr) while labelling
    and simulating."""
    ex, order, data_eval, was_training = held_out_stuck_states(model, dynamics, classifier, data, max_states, seed,
                                                               progress)
    choosers = CHOOSERS if model_based else ("network", "random")
    options = EscapeOptions(seed, model.config.n_samples, model.config.stuck_threshold, choosers, progress)
    figures, _ = timed_escape_figures(model, dynamics, classifier, model.task, ex.states[order],
                                      [data_eval.scenes[t] for t in ex.trajectory[order]], options)
    pred = model.recovery_probability(ex.states, ex.actions, ex.obstacles) if len(ex) else np.zeros(0)
    return {
        "task": model.task.name, "dataset_id": data.dataset_id, "held_out_split": was_training,
        "stuck_states": len(ex), "stuck_fraction": float((ex.state_probability <= model.config.stuck_threshold).mean()),
        "evaluated_states": len(order), "seed": seed, "test": "exact McNemar, one-sided (chooser > random)",
        **figures,
        "target_auroc": auroc(ex.target > 0, pred) if len(ex) else float("nan"),
        "target_mae": float(np.mean(np.abs(pred - ex.target))) if len(ex) else float("nan"),
    }
