"""Trajectory-level splits and the windows of a dataset's trajectories (`rope_planning.data.Dataset`)."""

from __future__ import annotations

import numpy as np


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
