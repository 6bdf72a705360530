"""Gripper-motion validity of many transitions from different states at once (the batched planner's).

`ClearanceMap.check` handles k actions from one state, as an OMPL extension needs; a batched tree
round moves from as many states as it has samples. This is the same rule on the same map
(constraints at the target, a swept sphere of the gripper clearance against the precomputed signed
distance grid, the same two lower bounds that prove a move free before its path is sampled), over
rows of (state, action); tests/test_batched_rrt.py checks it agrees with `ClearanceMap.check` row
by row.
"""

from __future__ import annotations

import numpy as np

from rope_planning.planning.clearance_map import ClearanceMap
from rope_planning.tasks.base import Task
from rope_planning.tasks.dual import DualArmTask


def gripper_targets_many(cm: ClearanceMap, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Gripper positions [K, G, 3] after clipped actions [K, A] from states [K, S]."""
    task = cm.task
    if cm._targets_flat is None:
        return np.stack([task.gripper_targets(s, a) for s, a in zip(states, actions)])
    if cm._state_map is None:
        base = np.stack([task.gripper_targets(s, cm._zero_action).ravel() for s in states])
    else:
        base = states @ cm._state_map[0] + cm._state_map[1]
    return (base + actions @ cm._targets_flat).reshape(len(actions), task.n_grippers, 3)


def constraints_many(cm: ClearanceMap, targets: np.ndarray) -> np.ndarray:
    """[K, G, 3] -> [K] the task's constraints; the dual-arm task's (workspace, gripper distance) vectorised
    too (ClearanceMap.constraints_ok calls the task once per row for any task but the base rule)."""
    task = cm.task
    if type(task).constraints_ok is DualArmTask.constraints_ok:
        lo, hi = task.workspace
        inside = ((targets >= lo - 1e-9) & (targets <= hi + 1e-9)).all(axis=(1, 2))
        gap = np.linalg.norm(targets[:, 0] - targets[:, 1], axis=-1)
        return inside & (gap <= task.options.max_gripper_distance)
    if type(task).constraints_ok is Task.constraints_ok:
        return cm.constraints_ok(targets)
    return np.array([task.constraints_ok(t) for t in targets], dtype=bool)


def cell_lower_bounds(cm: ClearanceMap, points: np.ndarray) -> np.ndarray:
    """[N, 3] -> [N]: the map's lower bound on the signed distance (m) at each point, -inf off the grid."""
    idx = np.floor((points - cm.lo) / cm.resolution).astype(int)
    inside = np.all((idx >= 0) & (idx < cm.shape), axis=-1)
    idx = np.minimum(np.maximum(idx, 0), cm.shape - 1)
    return np.where(inside, cm.min_distance[idx[:, 0], idx[:, 1], idx[:, 2]], -np.inf)


def check_many(cm: ClearanceMap, states: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """-> (validity [K], gripper targets [K, G, 3]) of clipped actions [K, A] from states [K, S]."""
    task = cm.task
    targets = gripper_targets_many(cm, states, actions)
    ok = constraints_many(cm, targets)
    if not cm.primitives or not ok.any():
        return ok, targets
    keep = np.flatnonzero(ok)
    starts = task.grippers(states[keep])  # [k, G, 3]
    moves = targets[keep] - starts
    g = task.n_grippers
    # the bounds of ClearanceMap.check: free when L < c_s - r or c_s + c_t - L >= 2 r
    c_s = cell_lower_bounds(cm, starts.reshape(-1, 3)).reshape(-1, g)
    c_t = cell_lower_bounds(cm, targets[keep].reshape(-1, 3)).reshape(-1, g)
    length = np.sqrt((moves * moves).sum(axis=-1))  # [k, G]
    free = (length < c_s - cm.radius) | (c_s + c_t - length >= 2.0 * cm.radius + 1e-9)
    near = ~free.all(axis=1)
    keep, starts, moves = keep[near], starts[near], moves[near]
    if not len(keep):
        return ok, targets
    paths = starts[:, :, None] + cm._u * moves[:, :, None]  # [k, G, P, 3]
    blocked = cm.points_blocked(paths.reshape(-1, 3)).reshape(paths.shape[:3])
    ok[keep[blocked.any(axis=(1, 2))]] = False
    return ok, targets
