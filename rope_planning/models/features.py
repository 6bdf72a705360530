"""Model inputs: the task's translation-invariant local frame and encodings of the environment.

Obstacle arguments are either one scene's `list[Obstacle]` shared by the whole batch, or a
per-sample `list[list[Obstacle]]` (training batches mix scenes); samples sharing a list object
are evaluated together.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rope_planning.geometry.obstacles import Obstacle, all_primitives
from rope_planning.geometry.sdf import grid_points, scene_sdf
from rope_planning.tasks import Task

SDF_CAP = 0.2  # m: obstacles farther than this from a point do not change its features
GRADIENT_STEP = 0.005  # m, central differences


def points(task: Task, states: Any) -> Any:
    """[..., S] -> [..., G+N, 3] grippers then rope points (numpy or torch)."""
    return states.reshape(*states.shape[:-1], task.n_grippers + task.n_points, 3)


def to_local(task: Task, states: Any) -> tuple[Any, Any]:
    """[..., S] -> (local states [..., S] with the frame origin subtracted from every point, origin [..., 3])."""
    origin = task.local_origin(states)
    local = points(task, states) - origin[..., None, :]
    return local.reshape(states.shape), origin


def from_local(task: Task, local: Any, origin: Any) -> Any:
    """Inverse of `to_local`."""
    return (points(task, local) + origin[..., None, :]).reshape(local.shape)


def per_sample_obstacles(obstacles: Any, batch: int) -> list[list[Obstacle]]:
    """Normalise an obstacle argument to one list per sample (shared objects where shared)."""
    if obstacles is None:
        return [[]] * batch
    if len(obstacles) and isinstance(obstacles[0], (list, tuple)):
        if len(obstacles) != batch:
            raise ValueError(f"{len(obstacles)} obstacle lists for a batch of {batch}")
        return [list(o) if isinstance(o, tuple) else o for o in obstacles]
    return [obstacles] * batch


def _grouped_sdf(query: np.ndarray, obstacles: list[list[Obstacle]]) -> np.ndarray:
    """query [B, ..., 3] with obstacles per sample -> [B, ...] signed distance capped at SDF_CAP."""
    out = np.full(query.shape[:-1], SDF_CAP)
    groups: dict[int, list[int]] = {}
    for i, obs in enumerate(obstacles):
        if obs:
            groups.setdefault(id(obs), []).append(i)
    for idx in groups.values():
        prims = all_primitives(obstacles[idx[0]])
        out[idx] = scene_sdf(query[idx], prims, max_distance=SDF_CAP)
    return out


def sdf_features(task: Task, states: np.ndarray, obstacles: Any, gradient: bool = True) -> np.ndarray:
    """Signed distance (m, capped at SDF_CAP) at every gripper and rope point, optionally with its
    spatial gradient: [B, S] -> [B, P] or [B, 4P] with P = G+N (distance, then gradient xyz per point)."""
    pts = points(task, np.asarray(states, dtype=np.float64))
    obs = per_sample_obstacles(obstacles, len(pts))
    if not gradient:
        return _grouped_sdf(pts, obs).astype(np.float32)
    offsets = np.concatenate([np.zeros((1, 3)), GRADIENT_STEP * np.eye(3), -GRADIENT_STEP * np.eye(3)])
    query = pts[:, None] + offsets[None, :, None, :]  # [B, 7, P, 3]
    d = _grouped_sdf(query, obs)
    grad = (d[:, 1:4] - d[:, 4:7]) / (2 * GRADIENT_STEP)  # [B, 3, P]
    return np.concatenate([d[:, 0], grad.transpose(0, 2, 1).reshape(len(pts), -1)], axis=1).astype(np.float32)


def sdf_feature_dim(task: Task, gradient: bool) -> int:
    return (task.n_grippers + task.n_points) * (4 if gradient else 1)


def default_grid(task: Task) -> tuple[list[int], float]:
    """Occupancy-grid shape (cells) and resolution (m): flat for table tasks, cubic in 3-D."""
    if task.gripper_mocap_height() is not None:
        return [24, 24, 4], 0.03
    return [16, 16, 16], 0.05


def occupancy_features(task: Task, states: np.ndarray, predicted: np.ndarray, obstacles: Any,
                       shape: list[int], resolution: float) -> np.ndarray:
    """Reference-style voxel input [B, 3, X, Y, Z] (float32): obstacle occupancy, current rope and
    grippers, predicted rope and grippers, in a grid of `resolution`-m cells centred on the predicted
    rope's centroid (on the table plane for planar tasks)."""
    pred_pts = points(task, np.asarray(predicted, dtype=np.float64))
    cur_pts = points(task, np.asarray(states, dtype=np.float64))
    b = len(pred_pts)
    shp = tuple(int(v) for v in shape)
    centers = pred_pts.mean(axis=1)
    floor = task.floor_height()
    if floor is not None:
        centers[:, 2] = floor + 0.5 * shp[2] * resolution
    cells = grid_points(np.zeros(3), shp, resolution)  # [X, Y, Z, 3] around the origin
    query = centers[:, None, None, None, :] + cells[None]
    grid = np.zeros((b, 3, *shp), dtype=np.float32)
    grid[:, 0] = _grouped_sdf(query, per_sample_obstacles(obstacles, b)) <= 0.0
    half = (np.asarray(shp) - 1) / 2.0
    for ch, pts in ((1, cur_pts), (2, pred_pts)):
        idx = np.rint((pts - centers[:, None, :]) / resolution + half).astype(int)  # [B, P, 3]
        inside = np.all((idx >= 0) & (idx < np.asarray(shp)), axis=-1)
        bi, pi = np.nonzero(inside)
        grid[bi, ch, idx[bi, pi, 0], idx[bi, pi, 1], idx[bi, pi, 2]] = 1.0
    return grid
