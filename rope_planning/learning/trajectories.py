"""The models' view of a dataset: trajectories as arrays, one scene each, plus windows and splits."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rope_planning.errors import RopePlanningError
from rope_planning.scenes import Scene, generate_scene
from rope_planning.sim import RopeEnv
from rope_planning.tasks.feasibility import sample_valid_action
from rope_planning.tasks import Task


@dataclass
class TrajectorySet:
    """states [M, T+1, S] and actions [M, T, A] (float32, m), `scenes[m]` the scene of trajectory m."""

    task: Task
    states: np.ndarray
    actions: np.ndarray
    scenes: list[Scene]
    dataset_id: str

    def __post_init__(self) -> None:
        m, t1, s = self.states.shape
        if s != self.task.state_dim:
            raise RopePlanningError(f"dataset states have {s} numbers, task {self.task.name!r} needs "
                                    f"{self.task.state_dim}")
        if self.actions.shape != (m, t1 - 1, self.task.action_dim):
            raise RopePlanningError(f"dataset actions have shape {self.actions.shape}, expected "
                                    f"{(m, t1 - 1, self.task.action_dim)}")
        if len(self.scenes) != m:
            raise RopePlanningError(f"dataset has {len(self.scenes)} scenes for {m} trajectories")

    def __len__(self) -> int:
        return self.states.shape[0]

    @property
    def steps(self) -> int:
        return self.actions.shape[1]

    @property
    def constrained(self) -> bool:
        """True when any trajectory has obstacles."""
        return any(s.obstacles for s in self.scenes)

    def subset(self, index: np.ndarray) -> TrajectorySet:
        index = np.asarray(index, dtype=int)
        return TrajectorySet(self.task, self.states[index], self.actions[index],
                             [self.scenes[i] for i in index], self.dataset_id)


def load_trajectories(path: str | Path) -> TrajectorySet:
    """Read a dataset directory written by `rope-planning collect`."""
    from rope_planning.data import load_dataset

    ds = load_dataset(path)
    return TrajectorySet(ds.task, np.asarray(ds.states, np.float32), np.asarray(ds.actions, np.float32),
                         list(ds.scenes), str(ds.dataset_id))


def simulate_trajectories(task: Task, kind: str, n: int, steps: int, seed: int) -> TrajectorySet:
    """Collect `n` random-action trajectories in memory (one generated scene each); for tests and demos.

    Actions repeat the previous one with the task's `repeat_prob` (`repeat_prob_cluttered` with
    obstacles); trajectories with an unstable step are replaced by the next seed.
    """
    repeat = task.options.repeat_prob_cluttered if kind == "cluttered" else task.options.repeat_prob
    states, actions, scenes = [], [], []
    k = 0
    while len(states) < n:
        scene = generate_scene(task, kind, seed * 100_003 + k)
        rng = np.random.default_rng([seed, k])
        k += 1
        env = RopeEnv(task, scene)
        s, _ = env.reset(seed=0)
        world = scene.collision_world() if scene.obstacles else None
        traj_s, traj_a, prev, ok = [s], [], None, True
        for _ in range(steps):
            a = sample_valid_action(task, s, rng, world, prev, repeat)
            s, _, _, _, info = env.step(a)
            if not info["stable"]:
                ok = False
                break
            traj_s.append(s)
            traj_a.append(a)
            prev = a
        if ok:
            states.append(traj_s)
            actions.append(traj_a)
            scenes.append(scene)
    st = np.asarray(states, np.float32)
    ac = np.asarray(actions, np.float32)
    digest = hashlib.sha256(st.tobytes() + ac.tobytes()).hexdigest()[:16]
    return TrajectorySet(task, st, ac, scenes, f"simulated-{kind}-{digest}")


def split_indices(n: int, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeded trajectory-level split -> (train indices, validation indices), both non-empty if n >= 2."""
    order = np.random.default_rng(seed).permutation(n)
    n_val = min(max(1, int(round(val_fraction * n))), n - 1) if n >= 2 else 0
    return np.sort(order[n_val:]), np.sort(order[:n_val])


def windows(states: np.ndarray, actions: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All length-`horizon` windows of [M, T+1, S] / [M, T, A] trajectories -> (starts [W, S],
    actions [W, H, A], targets [W, H, S]); window w comes from trajectory `window_scene_index(...)[w]`."""
    m, t = actions.shape[:2]
    h = min(horizon, t)
    starts, acts, targets = [], [], []
    for k in range(t - h + 1):
        starts.append(states[:, k])
        acts.append(actions[:, k:k + h])
        targets.append(states[:, k + 1:k + 1 + h])
    return (np.concatenate(starts), np.concatenate(acts), np.concatenate(targets))


def window_scene_index(m: int, t: int, horizon: int) -> np.ndarray:
    """Trajectory index [W] of each window in the order `windows` returns them."""
    h = min(horizon, t)
    return np.tile(np.arange(m), t - h + 1)
