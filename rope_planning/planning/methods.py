"""The planning methods compared in the benchmark, by name: a registry of small recipes.

A method = which dynamics model it plans with, which gate filters transitions, which recovery it
takes when not progressing, and which planner searches (OMPL or MPPI). `make_method(name)` looks one
up; `method_names()` lists them in registry order.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from rope_planning.errors import RopePlanningError
from rope_planning.geometry.collision import CollisionWorld
from rope_planning.models.interfaces import DynamicsModel, ModelSet, RecoveryModel, ReliabilityClassifier
from rope_planning.planning.config import PlannerConfig, ensemble_threshold
from rope_planning.planning.plan_result import PlanResult
from rope_planning.planning.recovery_policy import LearnedRecoveryPolicy, RandomRecovery, RecoveryPolicy
from rope_planning.planning.transition_gates import (AcceptAll, ClassifierGate, CollisionGate, EnsembleGate,
                                                     TransitionGate)
from rope_planning.scenes.scene import Scene
from rope_planning.tasks.base import Task



@dataclass(frozen=True)
class ModelRole:
    """One model a method can need: what it is called in messages and how to read it from a `ModelSet`."""

    description: str
    pick: Callable[[ModelSet], DynamicsModel | ReliabilityClassifier | RecoveryModel | None]


MODEL_ROLES: dict[str, ModelRole] = {
    "dynamics": ModelRole("a dynamics model", lambda models: models.dynamics),
    "full_dynamics": ModelRole("an environment-conditioned (full) dynamics model", lambda models: models.full_dynamics),
    "classifier": ModelRole("a reliability classifier", lambda models: models.classifier),
    "recovery": ModelRole("a recovery model", lambda models: models.recovery),
}
DYNAMICS_ROLES: dict[str, Callable[[ModelSet], DynamicsModel | None]] = {
    "dynamics": lambda models: models.dynamics, "full_dynamics": lambda models: models.full_dynamics}


class Planner(Protocol):
    def plan(self, start: np.ndarray, time_limit: float, seed: int = 0,
             max_extensions: int | None = None, clock: Callable[[], float] | None = None) -> PlanResult:
        """Plan from `start` [S] within `time_limit` s of `clock` (math.inf: no clock; default clock:
        wall, `time.perf_counter`; a trial passes its budget clock, planning/trial_clock.py) and
        `max_extensions` tree extensions (None: no cap); all randomness from `seed`;
        stats["extensions"] reports the count; planning_time is in seconds of `clock`."""
        ...


@dataclass
class MethodContext:
    """What a method's factories build from: one task, scene, model bundle and configuration."""

    task: Task
    scene: Scene
    models: ModelSet
    config: PlannerConfig
    world: CollisionWorld
    rng: np.random.Generator


def _no_gate(ctx: MethodContext) -> TransitionGate:
    return AcceptAll()


def _classifier_gate(ctx: MethodContext) -> TransitionGate:
    return ClassifierGate(ctx.models.classifier, ctx.scene.obstacles, ctx.config.gate.accept_threshold)


def _ensemble_gate(ctx: MethodContext) -> TransitionGate:
    return EnsembleGate(ensemble_threshold(ctx.config.gate, ctx.task.name))


def _collision_gate(ctx: MethodContext) -> TransitionGate:
    return CollisionGate(ctx.task, ctx.scene.obstacles)


def _learned_recovery(ctx: MethodContext) -> RecoveryPolicy:
    return LearnedRecoveryPolicy(ctx.task, ctx.models.recovery, ctx.world, ctx.config.recovery.samples,
                                 ctx.config.recovery.noise)


def _random_recovery(ctx: MethodContext) -> RecoveryPolicy:
    return RandomRecovery(ctx.task, ctx.world)


def _ompl(ctx: MethodContext, dynamics: DynamicsModel, gate: TransitionGate) -> Planner:
    """The tree planner `config.search.planner` names: an OMPL one, or the batched RRT."""
    if ctx.config.search.planner == "batched_rrt":
        from rope_planning.planning.batched_rrt import BatchedRrtPlanner

        return BatchedRrtPlanner(ctx.task, ctx.scene.obstacles, ctx.scene.goal, dynamics, gate, ctx.config.search)
    from rope_planning.planning.ompl_planner import OmplPlanner  # OMPL is imported only when used

    return OmplPlanner(ctx.task, ctx.scene.obstacles, ctx.scene.goal, dynamics, gate, ctx.config.search)


def _mppi(ctx: MethodContext, dynamics: DynamicsModel, gate: TransitionGate) -> Planner:
    from rope_planning.planning.mppi_planner import MppiPlanner

    return MppiPlanner(ctx.task, ctx.scene.obstacles, ctx.scene.goal, dynamics, ctx.config.mppi)


@dataclass(frozen=True)
class Method:
    name: str
    summary: str
    gate: Callable[[MethodContext], TransitionGate] = _no_gate
    recovery: Callable[[MethodContext], RecoveryPolicy] | None = None
    dynamics: str = "dynamics"  # the role (DYNAMICS_ROLES) of the model it plans with
    needs: tuple[str, ...] = ("dynamics",)
    search: Callable[[MethodContext, DynamicsModel, TransitionGate], Planner] = _ompl

    def check_models(self, models: ModelSet, task: Task) -> None:
        """Raise RopePlanningError unless every model the method needs is there and built for `task`."""
        for role in self.needs:
            model = MODEL_ROLES[role].pick(models)
            if model is None:
                raise RopePlanningError(f"method {self.name!r} needs {MODEL_ROLES[role].description}, and the "
                                        f"models given have none")
            trained_for = getattr(model, "task_name", None)  # a model outside the Protocols: refused below
            if trained_for != task.name:
                raise RopePlanningError(f"the {role} model was trained for task {trained_for!r}, "
                                        f"not {task.name!r}")
            model_task = getattr(model, "task", None)  # learned and kinematic models keep their Task
            if model_task is not None and getattr(model_task, "state_dim", task.state_dim) != task.state_dim:
                raise RopePlanningError(f"the {role} model expects states of {model_task.state_dim} numbers, "
                                        f"task {task.name!r} here has {task.state_dim}")

    def planning_dynamics(self, models: ModelSet) -> DynamicsModel:
        """The dynamics model the method plans with (its `dynamics` role; present once `check_models` passed)."""
        dynamics = DYNAMICS_ROLES[self.dynamics](models)
        if dynamics is None:
            raise RopePlanningError(f"method {self.name!r} needs {MODEL_ROLES[self.dynamics].description}, and "
                                    f"the models given have none")
        return dynamics

    def build(self, ctx: MethodContext, checked: bool = False) -> tuple[Planner, RecoveryPolicy | None]:
        """The planner and recovery policy of this method for `ctx`. `checked`: the caller has already run
        `check_models` on `ctx.models` (run_trial does, once per trial), so it is not run again."""
        if not checked:
            self.check_models(ctx.models, ctx.task)
        planner = self.search(ctx, self.planning_dynamics(ctx.models), self.gate(ctx))
        return planner, (self.recovery(ctx) if self.recovery else None)


METHODS: dict[str, Method] = {}


def register_method(method: Method) -> Method:
    if method.name in METHODS:
        raise ValueError(f"method {method.name!r} registered twice")
    METHODS[method.name] = method
    return method


def method_names() -> list[str]:
    return list(METHODS)


def make_method(name: str) -> Method:
    try:
        return METHODS[name]
    except KeyError:
        raise RopePlanningError(f"unknown method {name!r} (choose from {', '.join(METHODS)})") from None


for _m in (
    Method("classifier+recovery", "classifier-gated RRT; learned recovery when not progressing",
           _classifier_gate, _learned_recovery, needs=("dynamics", "classifier", "recovery")),
    Method("classifier", "classifier-gated RRT; replan when not progressing",
           _classifier_gate, needs=("dynamics", "classifier")),
    Method("classifier+random-recovery", "classifier-gated RRT; a random valid action when not progressing",
           _classifier_gate, _random_recovery, needs=("dynamics", "classifier")),
    Method("no-classifier", "RRT trusting the dynamics everywhere"),
    Method("full-dynamics", "RRT with the environment-conditioned dynamics, no classifier",
           dynamics="full_dynamics", needs=("full_dynamics",)),
    Method("ensemble-gating", "RRT rejecting transitions where the dynamics ensemble disagrees; random recovery",
           _ensemble_gate, _random_recovery),
    Method("collision-checking", "RRT rejecting transitions whose predicted rope penetrates obstacles; "
           "random recovery", _collision_gate, _random_recovery),
    Method("mppi", "MPPI (pytorch_mppi) on the learned dynamics, receding horizon", search=_mppi),
):
    register_method(_m)
