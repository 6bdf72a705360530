"""python-fcl collision world for a scene's obstacles: gripper/rope collision and distance queries."""

from __future__ import annotations

import fcl
import numpy as np

from rope_planning.geometry.obstacles import Obstacle, Primitive, all_primitives


def _fcl_object(prim: Primitive) -> fcl.CollisionObject:
    if prim.kind == "box":
        geom = fcl.Box(*(2 * prim.size))
    else:
        geom = fcl.Cylinder(float(prim.size[0]), float(2 * prim.size[1]))
    return fcl.CollisionObject(geom, fcl.Transform(prim.rotation(), prim.pos))


class CollisionWorld:
    """Obstacles of one scene in an fcl broad-phase manager.

    Queries take spheres (centres [K, 3], one radius), e.g. grippers or rope points.
    """

    def __init__(self, obstacles: list[Obstacle]):
        self.obstacles = list(obstacles)
        self.primitives = all_primitives(self.obstacles)
        self._objects = [_fcl_object(p) for p in self.primitives]
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        if self._objects:
            self._manager.registerObjects(self._objects)
            self._manager.setup()

    def __len__(self) -> int:
        return len(self._objects)

    def _sphere(self, center: np.ndarray, radius: float) -> fcl.CollisionObject:
        return fcl.CollisionObject(fcl.Sphere(float(radius)), fcl.Transform(np.asarray(center, float)))

    def spheres_in_collision(self, centers: np.ndarray, radius: float) -> np.ndarray:
        """[K, 3] -> [K] bool: does a sphere of `radius` at each centre touch any obstacle."""
        centers = np.atleast_2d(centers)
        out = np.zeros(len(centers), dtype=bool)
        if not self._objects:
            return out
        for i, c in enumerate(centers):
            req = fcl.CollisionRequest()
            data = fcl.CollisionData(request=req)
            self._manager.collide(self._sphere(c, radius), data, fcl.defaultCollisionCallback)
            out[i] = data.result.is_collision
        return out

    def in_collision(self, centers: np.ndarray, radius: float) -> bool:
        return bool(self.spheres_in_collision(centers, radius).any())

    def distances(self, centers: np.ndarray, radius: float = 0.0) -> np.ndarray:
        """[K, 3] -> [K] distance (m) from each sphere's surface to the nearest obstacle (<= 0 in contact)."""
        centers = np.atleast_2d(centers)
        out = np.full(len(centers), np.inf)
        if not self._objects:
            return out
        for i, c in enumerate(centers):
            req = fcl.DistanceRequest(enable_signed_distance=True)
            data = fcl.DistanceData(request=req)
            self._manager.distance(self._sphere(c, radius), data, fcl.defaultDistanceCallback)
            out[i] = data.result.min_distance
        return out

    def segment_in_collision(self, start: np.ndarray, end: np.ndarray, radius: float,
                             resolution: float = 0.01) -> bool:
        """Whether a sphere swept along the straight segment start->end ([3] each) touches an obstacle."""
        n = max(2, int(np.ceil(np.linalg.norm(np.asarray(end) - start) / resolution)) + 1)
        pts = np.linspace(start, end, n)
        return self.in_collision(pts, radius)
