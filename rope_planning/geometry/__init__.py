"""Obstacle geometry: primitives, signed distance, fcl collision, trimesh meshes."""

from rope_planning.geometry.collision import CollisionWorld
from rope_planning.geometry.obstacles import Obstacle, Primitive
from rope_planning.geometry.sdf import distance_field, occupancy_grid, scene_sdf

__all__ = ["CollisionWorld", "Obstacle", "Primitive", "distance_field", "occupancy_grid", "scene_sdf"]
