"""Fast, exact gripper-motion validity for many candidate actions at once.

A gripper action is valid when the task's constraints hold at the target and a sphere of radius
`task.gripper_clearance` swept along the straight gripper path touches no obstacle (the same rule as
`rope_planning.tasks.feasibility.action_valid`, which uses python-fcl one sphere at a time). Here the obstacles'
signed distance is precomputed on a grid over the workspace; since a signed distance is 1-Lipschitz,
a cell centre farther than radius + half a cell diagonal from every obstacle proves the whole cell
free, one nearer than radius - half diagonal proves it blocked, and only the few points in cells in
between are checked exactly, against only the primitives that can reach them. A move shorter than the
start cell's clearance (minus the radius), or one whose start and target clearances together prove
the segment free, needs no path check at all.
"""

from __future__ import annotations

import math

import numpy as np

from rope_planning.geometry.obstacles import Obstacle, all_primitives
from rope_planning.geometry.sdf import primitive_sdf
from rope_planning.tasks.base import Task

class ClearanceMap:
    """Swept-sphere collision checks of gripper moves among `obstacles`, vectorised over candidates."""

    def __init__(self, task: Task, obstacles: list[Obstacle], resolution: float = 0.01,
                 path_resolution: float = 0.01):
        self.task = task
        self.obstacles = list(obstacles)
        self.radius = task.gripper_clearance
        self.path_resolution = path_resolution
        max_len = float(np.max(np.abs(np.concatenate([task.action_low, task.action_high]))))
        # every gripper moves at most max_len * sqrt(3) per action; a fixed sample count keeps arrays regular
        n_path = max(2, int(np.ceil(max_len * np.sqrt(3.0) / path_resolution)) + 1)
        self._u = np.linspace(0.0, 1.0, n_path)[None, None, :, None]  # path fractions [1, 1, P, 1]
        lo, hi = task.workspace
        self._lo_flat = np.tile(lo - 1e-9, task.n_grippers)
        self._hi_flat = np.tile(hi + 1e-9, task.n_grippers)
        self.lo = lo - resolution
        self.shape = np.maximum(1, np.ceil((hi - lo) / resolution).astype(int) + 3)
        self.resolution = resolution
        self._lo_list, self._shape_list = self.lo.tolist(), self.shape.tolist()
        self._targets_map = self._affine_targets()
        self._targets_flat = None if self._targets_map is None else self._targets_map.reshape(task.action_dim, -1)
        self._zero_action = np.zeros(task.action_dim)
        self._state_map = None if self._targets_map is None else self._affine_in_state()
        self.primitives = all_primitives(self.obstacles)
        if len(self.primitives) > 62:
            raise ValueError(f"ClearanceMap supports up to 62 obstacle primitives, got {len(self.primitives)}")
        # per cell: bit j set when primitive j may come within `radius` of a point of the cell
        self.near = np.zeros(self.shape, dtype=np.int64)
        self.blocked = np.zeros(self.shape, dtype=bool)
        # per cell: a lower bound (m) on the signed distance of every point of the cell
        self.min_distance = np.full(self.shape, np.inf, dtype=np.float32)
        self.half_diag = 0.5 * resolution * np.sqrt(3.0)
        if self.primitives:
            axes = [self.lo[i] + (np.arange(self.shape[i]) + 0.5) * resolution for i in range(3)]
            centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
            for j, prim in enumerate(self.primitives):
                d = primitive_sdf(centres, prim)
                self.blocked |= d < self.radius - self.half_diag
                self.near[d <= self.radius + self.half_diag] |= 1 << j
                np.minimum(self.min_distance, d - self.half_diag, out=self.min_distance)

    def points_blocked(self, points: np.ndarray) -> np.ndarray:
        """[N, 3] -> [N] bool: a gripper sphere centred there touches an obstacle."""
        if not self.primitives:
            return np.zeros(len(points), dtype=bool)
        idx = np.floor((points - self.lo) / self.resolution).astype(int)
        inside = np.all((idx >= 0) & (idx < self.shape), axis=-1)
        idx = np.clip(idx, 0, self.shape - 1)
        cell = (idx[:, 0], idx[:, 1], idx[:, 2])
        blocked = self.blocked[cell] & inside
        near = np.where(inside, self.near[cell], (1 << len(self.primitives)) - 1)
        near[blocked] = 0
        unsure = np.flatnonzero(near)
        if len(unsure):
            mask = near[unsure]
            for j in range(len(self.primitives)):
                hit = unsure[(mask >> j) & 1 == 1]
                if len(hit):
                    blocked[hit] |= primitive_sdf(points[hit], self.primitives[j]) < self.radius
        return blocked

    def _affine_targets(self) -> np.ndarray | None:
        """[A, G, 3] matrix M with gripper_targets(s, a) = gripper_targets(s, 0) + clip(a) @ M, when the task's
        targets are affine in the clipped action (checked on random states and actions), else None."""
        task = self.task
        rng = np.random.default_rng(0)
        lo, hi = task.workspace
        base_state = np.zeros(task.state_dim)
        base = task.gripper_targets(base_state, np.zeros(task.action_dim))
        scale = 0.5 * float(np.max(task.action_high))
        m = np.stack([(task.gripper_targets(base_state, scale * e) - base) / scale for e in np.eye(task.action_dim)])
        for _ in range(8):
            s = np.concatenate([rng.uniform(lo, hi, (task.n_grippers, 3)).ravel(),
                                rng.normal(size=3 * task.n_points)])
            a = task.clip_action(rng.uniform(task.action_low, task.action_high))
            expect = task.gripper_targets(s, np.zeros(task.action_dim)) + np.tensordot(a, m, axes=1)
            if not np.allclose(task.gripper_targets(s, a), expect, atol=1e-9):
                return None
        return m

    def _affine_in_state(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(P [S, 3G], q [3G]) with gripper_targets(s, 0) = s @ P + q when that holds (checked on random
        states), else None: one product instead of a call into the task per extension."""
        task, a0 = self.task, self._zero_action
        q = task.gripper_targets(np.zeros(task.state_dim), a0).ravel()
        p = np.stack([task.gripper_targets(e, a0).ravel() - q for e in np.eye(task.state_dim)])
        rng = np.random.default_rng(1)
        lo, hi = task.workspace
        for _ in range(8):
            s = np.concatenate([rng.uniform(lo, hi, (task.n_grippers, 3)).ravel(), rng.normal(size=3 * task.n_points)])
            if not np.allclose(task.gripper_targets(s, a0).ravel(), s @ p + q, atol=1e-9):
                return None
        return p, q

    def gripper_targets(self, state: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Gripper positions [K, G, 3] after clipped actions [K, A] from `state` [S]."""
        if self._targets_map is None:
            return np.stack([self.task.gripper_targets(state, a) for a in actions])
        if self._state_map is None:
            base = self.task.gripper_targets(state, self._zero_action).ravel()
        else:
            base = state @ self._state_map[0] + self._state_map[1]
        return (base + actions @ self._targets_flat).reshape(len(actions), self.task.n_grippers, 3)

    def constraints_ok(self, targets: np.ndarray) -> np.ndarray:
        """[K, G, 3] -> [K] the task's constraints; vectorised when the task keeps the base workspace rule."""
        if type(self.task).constraints_ok is Task.constraints_ok:
            flat = targets.reshape(len(targets), -1)
            return ((flat >= self._lo_flat) & (flat <= self._hi_flat)).all(axis=1)
        return np.array([self.task.constraints_ok(t) for t in targets], dtype=bool)

    def actions_valid(self, state: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Validity [K] of clipped actions [K, A] from `state` [S] (constraints at the target, swept path clear)."""
        return self.check(state, actions)[0]

    def _lower_bound(self, p: list[float]) -> float:
        """The cell's lower bound on the signed distance at point `p` [3] (-inf outside the grid)."""
        i, j, k = (math.floor((p[d] - self._lo_list[d]) / self.resolution) for d in range(3))
        if 0 <= i < self._shape_list[0] and 0 <= j < self._shape_list[1] and 0 <= k < self._shape_list[2]:
            return float(self.min_distance[i, j, k])
        return -math.inf

    def _single_move_free(self, start: list[list[float]], target: list[list[float]]) -> bool:
        """The bound of `check` for one move of G grippers ([G][3] each): True when proven free."""
        r = self.radius
        for s, t in zip(start, target):
            c_s = self._lower_bound(s)
            if c_s == -math.inf:
                return False
            length = math.sqrt((t[0] - s[0]) ** 2 + (t[1] - s[1]) ** 2 + (t[2] - s[2]) ** 2)
            if not (length < c_s - r or c_s + self._lower_bound(t) - length >= 2.0 * r + 1e-9):
                return False
        return True

    def check(self, state: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """-> (validity [K], gripper targets [K, G, 3]) of clipped actions [K, A] from `state` [S]."""
        start = self.task.grippers(state)  # [G, 3]
        targets = self.gripper_targets(state, actions)  # [K, G, 3]
        ok = self.constraints_ok(targets)
        if not self.primitives or not ok.any():
            return ok, targets
        keep = np.flatnonzero(ok)
        moves = targets[keep] - start[None]  # [k, G, 3]
        # No path check where a bound proves the move free. With c = a cell's lower bound on the signed
        # distance (1-Lipschitz) at the start (c_s) and the target (c_t) and L the move's length, a point
        # t along the segment has distance >= max(c_s - t, c_t - (L - t)) >= (c_s + c_t - L) / 2; so the
        # swept sphere touches nothing when L < c_s - radius or c_s + c_t - L >= 2 radius.
        g = len(start)
        if len(keep) == 1 and self._single_move_free(start.tolist(), targets[keep[0]].tolist()):
            return ok, targets  # (the same bound in Python floats: cheaper than numpy for one move)
        ends = np.concatenate([start, targets[keep].reshape(-1, 3)])  # [G + kG, 3]
        idx = np.floor((ends - self.lo) / self.resolution).astype(int)
        inside = np.all((idx >= 0) & (idx < self.shape), axis=-1)
        if inside[:g].all():
            idx = np.minimum(np.maximum(idx, 0), self.shape - 1)
            c = np.where(inside, self.min_distance[idx[:, 0], idx[:, 1], idx[:, 2]], -np.inf)
            c_s, c_t = c[:g], c[g:].reshape(-1, g)
            length = np.sqrt((moves * moves).sum(axis=-1))  # [k, G]
            free = (length < c_s - self.radius) | (c_s + c_t - length >= 2.0 * self.radius + 1e-9)
            near = ~free.all(axis=1)
            if not near.all():
                keep, moves = keep[near], moves[near]
                if not len(keep):
                    return ok, targets
        paths = start[None, :, None] + self._u * moves[:, :, None]  # [k, G, P, 3]
        blocked = self.points_blocked(paths.reshape(-1, 3)).reshape(paths.shape[:3])
        ok[keep[blocked.any(axis=(1, 2))]] = False
        return ok, targets
