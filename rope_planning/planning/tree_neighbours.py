"""Nearest tree vertex of many query points at once, for a tree that only grows (planning/batched_rrt.py).

Vertices [N, D] (the planner's weighted coordinates) are kept in a growing array. The oldest ones are
indexed by a scipy cKDTree, rebuilt when the unindexed tail outgrows `rebuild_fraction` of it; the
tail is searched by brute force (one matrix product). Exact: the answer is the vertex at the least
Euclidean distance (ties: either of them, the same one on every run).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


class TreeNeighbours:
    """Points [N, D] added in batches; `nearest(queries [B, D]) -> [B]` indices into the added order."""

    def __init__(self, dim: int, capacity: int = 1024, min_indexed: int = 2048, rebuild_fraction: float = 0.25):
        self.points = np.empty((capacity, dim))
        self.sq_norms = np.empty(capacity)
        self.n = 0
        self.min_indexed = min_indexed
        self.rebuild_fraction = rebuild_fraction
        self._kd: cKDTree | None = None
        self._indexed = 0

    def add(self, points: np.ndarray) -> None:
        k = len(points)
        if self.n + k > len(self.points):
            cap = max(2 * len(self.points), self.n + k)
            self.points = np.concatenate([self.points[: self.n], np.empty((cap - self.n, self.points.shape[1]))])
            self.sq_norms = np.concatenate([self.sq_norms[: self.n], np.empty(cap - self.n)])
        self.points[self.n: self.n + k] = points
        self.sq_norms[self.n: self.n + k] = (points * points).sum(axis=1)
        self.n += k
        tail = self.n - self._indexed
        if self.n >= self.min_indexed and tail > self.rebuild_fraction * self._indexed:
            self._kd = cKDTree(self.points[: self.n], balanced_tree=False, compact_nodes=False)
            self._indexed = self.n

    def nearest(self, queries: np.ndarray) -> np.ndarray:
        """[B, D] -> [B] index of the nearest added point (needs at least one)."""
        if self.n == 0:
            raise ValueError("nearest: no points added")
        lo = self._indexed
        best = np.zeros(len(queries), dtype=np.int64)
        best_d2 = np.full(len(queries), np.inf)
        if self._kd is not None:
            d, i = self._kd.query(queries, k=1)
            best, best_d2 = np.asarray(i, dtype=np.int64), np.asarray(d) ** 2
        if self.n > lo:
            tail = self.points[lo: self.n]
            d2 = self.sq_norms[lo: self.n][None] - 2.0 * (queries @ tail.T) + (queries * queries).sum(axis=1)[:, None]
            j = np.argmin(d2, axis=1)
            dj = d2[np.arange(len(queries)), j]
            closer = dj < best_d2
            best[closer] = lo + j[closer]
        return best
