"""Registered rope tasks."""

from rope_planning.tasks import dragging, dual  # noqa: F401  (registration side effect)
from rope_planning.tasks.base import RopeConfig, SimConfig, Task
from rope_planning.tasks.options import DraggingOptions, DualOptions, TaskOptions
from rope_planning.tasks.registry import (make_task, register_task, task_class, task_from_config, task_names,
                                          unregister_task)

__all__ = ["DraggingOptions", "DualOptions", "RopeConfig", "SimConfig", "Task", "TaskOptions", "make_task",
           "register_task", "task_class", "task_from_config", "task_names", "unregister_task"]
