"""Task registry: tasks are looked up by name; adding a task is one module plus `register_task`."""

from __future__ import annotations

from typing import Any

from rope_planning.tasks.base import RopeConfig, SimConfig, Task

_REGISTRY: dict[str, type[Task]] = {}


def register_task(cls: type[Task]) -> type[Task]:
    """Register task class `cls` under `cls.name` (a class decorator); the rest of the package reads every
    task fact (gripper count and names, gym id, ...) from the class."""
    if not cls.name:
        raise ValueError(f"{cls.__name__} has no name")
    if len(cls.gripper_names) != cls.n_grippers:
        raise ValueError(f"{cls.__name__} names {len(cls.gripper_names)} grippers, has {cls.n_grippers}")
    _REGISTRY[cls.name] = cls
    return cls


def unregister_task(name: str) -> None:
    """Remove task `name` from the registry (tests that register a task of their own)."""
    task_class(name)
    del _REGISTRY[name]


def task_names() -> list[str]:
    return sorted(_REGISTRY)


def task_class(name: str) -> type[Task]:
    """The registered class of task `name` (its class-level facts: tolerances, thresholds)."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown task {name!r} (registered: {', '.join(task_names())})")
    return _REGISTRY[name]


def make_task(name: str, rope: dict[str, Any] | RopeConfig | None = None,
              sim: dict[str, Any] | SimConfig | None = None, options: dict[str, Any] | None = None) -> Task:
    """Build a registered task; `rope`/`sim`/`options` override its defaults (as in `Task.config()`)."""
    cls = task_class(name)
    if isinstance(rope, dict):
        base = cls().rope.__dict__ | rope
        rope = RopeConfig(**base)
    if isinstance(sim, dict):
        base = cls().sim.__dict__ | {k: tuple(v) if isinstance(v, list) else v for k, v in sim.items()}
        sim = SimConfig(**base)
    return cls(rope=rope, sim=sim, **(options or {}))


def task_from_config(config: dict[str, Any]) -> Task:
    """Inverse of `Task.config()`."""
    return make_task(config["name"], rope=config.get("rope"), sim=config.get("sim"),
                     options=config.get("options"))
