"""A scene: obstacles + start state + goal, stored as a small human-readable JSON file."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rope_planning.atomic_files import atomic_write_text
from rope_planning.geometry.collision import CollisionWorld
from rope_planning.geometry.obstacles import Obstacle
from rope_planning.geometry.sdf import scene_sdf
from rope_planning.previews import preview
from rope_planning.scenes.field_checks import SceneError
from rope_planning.scenes.scene_checks import REQUIRED_FIELDS, SCENE_FORMAT, check_scene_dict
from rope_planning.tasks import Task, make_task, task_from_config

MAX_SCENE_BYTES = 10_000_000  # a scene of 1000 obstacles is ~200 kB

__all__ = ["MAX_SCENE_BYTES", "REQUIRED_FIELDS", "SCENE_FORMAT", "DuplicateKey", "Scene", "SceneError", "loads_unique",
           "start_problem"]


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
        return task_from_config({"name": self.task, **self.task_config}) if self.task_config else make_task(self.task)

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
        """Build a scene from its JSON object. Every field's type and range is always checked
        (`check_scene_dict`); `validate` adds the collision checks of `validate()`."""
        task = check_scene_dict(d)
        try:
            obstacles = []
            for i, o in enumerate(d["obstacles"]):
                try:
                    obstacles.append(Obstacle.from_dict(o))
                except (TypeError, ValueError) as e:
                    raise SceneError(f"obstacles[{i}]: {e}") from None
            scene = cls(task=d["task"], obstacles=obstacles, start=np.asarray(d["start"], dtype=float),
                        goal=np.asarray(d["goal"], dtype=float), kind=d.get("kind") or "cluttered",
                        seed=d.get("seed"), task_config=d.get("task_config") or {})
        except (TypeError, ValueError) as e:
            raise SceneError(f"invalid scene: {e}") from None
        if validate:
            scene._check_placement(task)
        return scene

    def save(self, path: str | Path) -> None:
        atomic_write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path, validate: bool = True) -> Scene:
        path = Path(path)
        try:
            if path.is_dir():
                raise SceneError(f"{path}: is a folder, not a scene file")
            if path.exists() and path.stat().st_size > MAX_SCENE_BYTES:
                raise SceneError(f"{path}: {path.stat().st_size} bytes, larger than a scene file can be "
                                 f"({MAX_SCENE_BYTES})")
            data = loads_unique(path.read_text())
        except DuplicateKey as e:
            raise SceneError(f"{path}: duplicate key {preview(e.key)} in one JSON object (each key may appear "
                             f"once; which value was meant is unclear)") from None
        except FileNotFoundError:
            raise SceneError(f"scene file not found: {path}") from None
        except json.JSONDecodeError as e:
            raise SceneError(f"{path}: not valid JSON ({e.msg} at line {e.lineno})") from None
        except UnicodeDecodeError:
            raise SceneError(f"{path}: not a text (UTF-8) file") from None
        except RecursionError:
            raise SceneError(f"{path}: JSON nested too deeply") from None
        except OSError as e:
            raise SceneError(f"{path}: cannot read ({e.strerror})") from None
        try:
            return cls.from_dict(data, validate=validate)
        except SceneError as e:
            raise SceneError(f"{path}: {e}") from None

    # ---- checks --------------------------------------------------------------------
    def validate(self, clearance: float = 0.0) -> None:
        """Raise SceneError unless every field is of the right type and range (`check_scene_dict`)
        and start and goal are collision-free."""
        if np.shape(self.start) != (np.size(self.start),) or np.shape(self.goal) != (np.size(self.goal),):
            raise SceneError("start and goal must be flat lists of numbers")
        self._check_placement(check_scene_dict(self._raw_dict()), clearance)

    def _raw_dict(self) -> dict[str, Any]:
        """`to_dict()` without rounding, for checks."""
        return {**self.to_dict(), "goal": np.asarray(self.goal).tolist(), "start": np.asarray(self.start).tolist()}

    def _check_placement(self, task: Task, clearance: float = 0.0) -> None:
        problem = start_problem(task, self.obstacles, self.start, clearance)
        if problem:
            raise SceneError(f"start state in collision: {problem}")
        if not self.obstacles:
            return
        if scene_sdf(self.goal, self.obstacles) <= 0.0:
            raise SceneError(f"goal {np.round(self.goal, 3).tolist()} is inside an obstacle")


class DuplicateKey(ValueError):
    def __init__(self, key: str):
        super().__init__(key)
        self.key = key


def loads_unique(text: str) -> Any:
    """`json.loads`, refusing a key given twice in one object (`DuplicateKey`, with `.key`)."""
    return json.loads(text, object_pairs_hook=_unique_keys)


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """`object_pairs_hook` of json.loads: the object as a dict, refusing a key given twice (which plain
    json.loads resolves silently to the last value)."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise DuplicateKey(key)
        out[key] = value
    return out


def start_problem(task: Task, obstacles: list[Obstacle], state: np.ndarray, clearance: float = 0.0) -> str:
    """Why `state` [S] is not a valid start among `obstacles` ('' when it is)."""
    grippers = task.grippers(state)
    if not task.constraints_ok(grippers):
        return "grippers violate the task's workspace or distance constraints"
    if not obstacles:
        return ""
    world = CollisionWorld(obstacles)
    if world.in_collision(grippers, task.gripper_clearance + clearance):
        return "a gripper overlaps an obstacle"
    sdf = scene_sdf(task.rope_points(state), obstacles)
    if np.any(sdf < task.rope.radius * 0.5 + clearance):
        return f"rope point {int(np.argmin(sdf))} overlaps an obstacle"
    return ""
