"""Analytic signed distance to obstacle primitives, vectorised over query points (numpy).

Negative inside an obstacle. Used for clearance checks, penetration measurement and the cheap
environment encoding (distance field sampled at the rope points) of the learned models.
"""

from __future__ import annotations

import numpy as np

from rope_planning.geometry.obstacles import Obstacle, Primitive, all_primitives


def primitive_sdf(points: np.ndarray, prim: Primitive) -> np.ndarray:
    """[..., 3] world points -> [...] signed distance (m) to one primitive."""
    local = (points - prim.pos) @ prim.rotation()  # rotate world->local (R^T p, row-vector form)
    if prim.kind == "box":
        q = np.abs(local) - prim.size
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        inside = np.minimum(q.max(axis=-1), 0.0)
        return outside + inside
    radius, half_h = prim.size
    q = np.stack([np.linalg.norm(local[..., :2], axis=-1) - radius, np.abs(local[..., 2]) - half_h], axis=-1)
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


def scene_sdf(points: np.ndarray, obstacles: list[Obstacle] | list[Primitive],
              max_distance: float = 1.0) -> np.ndarray:
    """[..., 3] -> [...] signed distance to the nearest obstacle, capped at `max_distance` (m)."""
    prims = [p for p in obstacles if isinstance(p, Primitive)] or all_primitives(obstacles)  # type: ignore[arg-type]
    out = np.full(np.shape(points)[:-1], float(max_distance))
    for prim in prims:
        np.minimum(out, primitive_sdf(points, prim), out=out)
    return out


def grid_points(center: np.ndarray, shape: tuple[int, int, int], resolution: float) -> np.ndarray:
    """Cell centres [X, Y, Z, 3] of a grid of `resolution`-metre cells centred on `center` [3]."""
    axes = [(np.arange(n) - (n - 1) / 2.0) * resolution + c for n, c in zip(shape, center)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def distance_field(center: np.ndarray, obstacles: list[Obstacle], shape: tuple[int, int, int],
                   resolution: float) -> np.ndarray:
    """Signed distance [X, Y, Z] (m) sampled on a local grid around `center`."""
    return scene_sdf(grid_points(center, shape, resolution), obstacles)


def occupancy_grid(center: np.ndarray, obstacles: list[Obstacle], shape: tuple[int, int, int],
                   resolution: float) -> np.ndarray:
    """Boolean occupancy [X, Y, Z] of the local grid around `center`."""
    return distance_field(center, obstacles, shape, resolution) <= 0.0
