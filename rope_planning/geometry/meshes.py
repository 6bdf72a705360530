"""Obstacles as trimesh meshes (for viewing, export and mesh-based queries)."""

from __future__ import annotations

import numpy as np
import trimesh

from rope_planning.geometry.obstacles import Obstacle, Primitive


def primitive_mesh(prim: Primitive) -> trimesh.Trimesh:
    tf = np.eye(4)
    tf[:3, :3] = prim.rotation()
    tf[:3, 3] = prim.pos
    if prim.kind == "box":
        return trimesh.creation.box(extents=2 * prim.size, transform=tf)
    return trimesh.creation.cylinder(radius=prim.size[0], height=2 * prim.size[1], transform=tf, sections=24)


def obstacle_mesh(obstacle: Obstacle) -> trimesh.Trimesh:
    """One watertight-per-piece mesh of an obstacle (a hook is the union of its boxes)."""
    parts = [primitive_mesh(p) for p in obstacle.primitives()]
    return parts[0] if len(parts) == 1 else trimesh.util.concatenate(parts)


def scene_meshes(obstacles: list[Obstacle]) -> list[trimesh.Trimesh]:
    return [obstacle_mesh(o) for o in obstacles]
