"""Nearest tree vertex of many query points at once, for a tree that only grows (planning/batched_rrt.py).

Brute force in one float32 matrix product: argmin_j |q - p_j|^2 = argmin_j (|p_j|^2 / 2 - q . p_j), with
the vertices kept transposed ([D, capacity]) so the product reads them in place. Measured against a
scipy cKDTree on the planner's trees (33-81 dimensions, uniform queries over the state box, a few
thousand vertices): the product was as fast or faster (docs/performance.md). Exact up to float32
rounding of the distances (vertices closer to a tie than that may swap), and the same answer on every run.
"""

from __future__ import annotations

import numpy as np


class TreeNeighbours:
    """Points [N, D] added in batches; `nearest(queries [B, D]) -> [B]` indices into the added order."""

    def __init__(self, dim: int, capacity: int = 1024):
        self.points = np.empty((capacity, dim))  # float64, as added
        self._t = np.empty((dim, capacity), dtype=np.float32)  # transposed float32 copy for the product
        self._half_sq = np.empty(capacity, dtype=np.float32)
        self.n = 0

    def add(self, points: np.ndarray) -> None:
        k = len(points)
        if self.n + k > len(self.points):
            cap = max(2 * len(self.points), self.n + k)
            grown = np.empty((cap, self.points.shape[1]))
            grown[: self.n] = self.points[: self.n]
            t = np.empty((self.points.shape[1], cap), dtype=np.float32)
            t[:, : self.n] = self._t[:, : self.n]
            half = np.empty(cap, dtype=np.float32)
            half[: self.n] = self._half_sq[: self.n]
            self.points, self._t, self._half_sq = grown, t, half
        self.points[self.n: self.n + k] = points
        p32 = np.asarray(points, dtype=np.float32)
        self._t[:, self.n: self.n + k] = p32.T
        self._half_sq[self.n: self.n + k] = 0.5 * (p32 * p32).sum(axis=1)
        self.n += k

    def nearest(self, queries: np.ndarray) -> np.ndarray:
        """[B, D] -> [B] index of the nearest added point (needs at least one)."""
        if self.n == 0:
            raise ValueError("nearest: no points added")
        prod = np.asarray(queries, dtype=np.float32) @ self._t[:, : self.n]  # [B, N]
        np.subtract(self._half_sq[: self.n], prod, out=prod)
        return np.argmin(prod, axis=1)
