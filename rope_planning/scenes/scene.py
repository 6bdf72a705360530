"""A scene: obstacles + start state + goal, stored as a small human-readable JSON file."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rope_planning.errors import RopePlanningError
from rope_planning.geometry.collision import CollisionWorld
from rope_planning.geometry.obstacles import Obstacle
from rope_planning.geometry.sdf import scene_sdf
from rope_planning.tasks import Task, make_task, task_from_config

SCENE_FORMAT = 1
REQUIRED_FIELDS = ("task", "obstacles", "start", "goal")


class SceneError(RopePlanningError, ValueError):
    """A scene file that cannot be used (missing fields, bad sizes, start or goal in collision)."""


@dataclass
class Scene:
    task: str
    obstacles: list[Obstacle]
    start: np.ndarray  # [S] task state (m)
    goal: np.ndarray  # [3] target for the task's goal point (m)
    kind: str = "cluttered"
    seed: int | None = None
    task_config: dict[str, Any] = field(default_factory=dict)

    def make_task(self) -> Task:
        return task_from_config(self.task_config) if self.task_config else make_task(self.task)

    def collision_world(self) -> CollisionWorld:
        return CollisionWorld(self.obstacles)

    # ---- serialisation -------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "format": SCENE_FORMAT,
            "task": self.task,
            "kind": self.kind,
            "seed": self.seed,
            "goal": [round(float(v), 6) for v in self.goal],
            "start": [round(float(v), 6) for v in self.start],
            "obstacles": [o.to_dict() for o in self.obstacles],
            "task_config": self.task_config,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any], validate: bool = True) -> Scene:
        if not isinstance(d, dict):
            raise SceneError("scene must be a JSON object")
        missing = [k for k in REQUIRED_FIELDS if k not in d]
        if missing:
            raise SceneError(f"scene is missing field(s): {', '.join(missing)}")
        try:
            obstacles = [Obstacle.from_dict(o) for o in d["obstacles"]]
            scene = cls(task=d["task"], obstacles=obstacles, start=np.asarray(d["start"], dtype=float),
                        goal=np.asarray(d["goal"], dtype=float), kind=d.get("kind", "cluttered"),
                        seed=d.get("seed"), task_config=d.get("task_config") or {})
        except (TypeError, ValueError) as e:
            raise SceneError(f"invalid scene: {e}") from None
        if validate:
            scene.validate()
        return scene

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path, validate: bool = True) -> Scene:
        try:
            data = json.loads(Path(path).read_text())
        except FileNotFoundError:
            raise SceneError(f"scene file not found: {path}") from None
        except json.JSONDecodeError as e:
            raise SceneError(f"{path}: not valid JSON ({e.msg} at line {e.lineno})") from None
        try:
            return cls.from_dict(data, validate=validate)
        except SceneError as e:
            raise SceneError(f"{path}: {e}") from None

    # ---- checks --------------------------------------------------------------------
    def validate(self, clearance: float = 0.0) -> None:
        """Raise SceneError unless shapes fit the task and start and goal are collision-free."""
        try:
            task = self.make_task()
        except (TypeError, ValueError) as e:
            raise SceneError(str(e)) from None
        if self.start.shape != (task.state_dim,):
            raise SceneError(f"start has {self.start.size} numbers, task {task.name!r} needs {task.state_dim}")
        if self.goal.shape != (3,):
            raise SceneError(f"goal needs 3 numbers, got {self.goal.size}")
        if not (np.isfinite(self.start).all() and np.isfinite(self.goal).all()):
            raise SceneError("start and goal must be finite")
        problem = start_problem(task, self.obstacles, self.start, clearance)
        if problem:
            raise SceneError(f"start state in collision: {problem}")
        if not self.obstacles:
            return
        if scene_sdf(self.goal, self.obstacles) <= 0.0:
            raise SceneError(f"goal {np.round(self.goal, 3).tolist()} is inside an obstacle")


def start_problem(task: Task, obstacles: list[Obstacle], state: np.ndarray, clearance: float = 0.0) -> str:
    """Why `state` [S] is not a valid start among `obstacles` ('' when it is)."""
    grippers = task.grippers(state)
    if not task.constraints_ok(grippers):
        return "grippers violate the task's workspace or distance constraints"
    if not obstacles:
        return ""
    world = CollisionWorld(obstacles)
    if world.in_collision(grippers, task.rope.radius * 1.5 + clearance):
        return "a gripper overlaps an obstacle"
    sdf = scene_sdf(task.rope_points(state), obstacles)
    if np.any(sdf < task.rope.radius * 0.5 + clearance):
        return f"rope point {int(np.argmin(sdf))} overlaps an obstacle"
    return ""
