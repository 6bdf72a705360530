"""A stand-in for the `time` module (or a clock callable) whose `perf_counter` advances a fixed tick
per reading: wall-clock budgets tested without the wall clock; and the budget tests' scene."""

import numpy as np

from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task


def unreachable_dragging():
    """(dragging task, cluttered scene 1 with its goal moved out of reach): a trial runs to its budget."""
    task = make_task("dragging")
    scene = generate_scene(task, "cluttered", 1)
    return task, scene.__class__(**{**scene.__dict__, "goal": np.array([-0.7, 0.75, task.rope.radius])})


class FakeClock:
    def __init__(self, tick: float):
        self.now, self.tick = 0.0, tick

    def perf_counter(self) -> float:
        self.now += self.tick
        return self.now
