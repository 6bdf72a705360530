"""MPPI (pytorch_mppi) on the same learned dynamics: the peer a user might pick instead of the planner.

Receding horizon: each `plan` call runs a few MPPI passes from the current state and returns the first
action of the nominal sequence (made valid if needed: shortened towards zero, the zero action always
being valid). Cost per predicted state: goal distance (m) + `collision_penalty` x (rope penetration
into obstacles + gripper penetration + gripper distance outside the workspace and constraints).
One pass costs `mppi.horizon` batched model calls, reported as that many "extensions" (the unit of an
extension budget); the samples of a call are drawn from `seed` alone.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import torch
from pytorch_mppi import MPPI

from rope_planning.geometry.collision import CollisionWorld
from rope_planning.geometry.obstacles import Obstacle
from rope_planning.geometry.sdf import scene_sdf
from rope_planning.models.interfaces import DynamicsModel
from rope_planning.planning.config_parts import MppiConfig
from rope_planning.planning.plan_result import PlanResult, rollout_plan
from rope_planning.tasks.feasibility import action_valid
from rope_planning.tasks.base import Task


class MppiPlanner:
    """Same `plan(start, time_limit, seed, max_extensions) -> PlanResult` contract as `OmplPlanner`."""

    def __init__(self, task: Task, obstacles: list[Obstacle], goal: np.ndarray, dynamics: DynamicsModel,
                 config: MppiConfig):
        self.task = task
        self.obstacles = list(obstacles)
        self.world = CollisionWorld(self.obstacles)
        self.goal = np.asarray(goal, dtype=float)
        self.dynamics = dynamics
        self.config = config
        self.nominal: torch.Tensor | None = None  # warm start carried between calls

    # ---- cost and dynamics on torch tensors ------------------------------------------------
    def _dynamics(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        a = self.task.clip_action(actions.numpy())
        nxt = self.dynamics.predict(states.numpy().astype(np.float32), a.astype(np.float32), self.obstacles)
        return torch.from_numpy(np.asarray(nxt, dtype=np.float64))

    def state_cost(self, states: np.ndarray) -> np.ndarray:
        """[K, S] -> [K] goal distance + penalties (see module docstring)."""
        task = self.task
        cost = task.goal_distance(states, self.goal)
        lo, hi = task.workspace
        grippers = task.grippers(states)
        violation = (np.maximum(lo - grippers, 0.0) + np.maximum(grippers - hi, 0.0)).sum(axis=(-1, -2))
        violation += task.gripper_gap_excess(grippers)
        if self.obstacles:
            rope = scene_sdf(task.rope_points(states), self.obstacles)
            violation += np.maximum(task.rope.radius - rope, 0.0).sum(-1)
            grip = scene_sdf(grippers, self.obstacles)
            violation += np.maximum(task.gripper_clearance - grip, 0.0).sum(-1)
        return cost + self.config.collision_penalty * violation

    def _running_cost(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        return torch.from_numpy(self.state_cost(states.numpy()))

    # ---- planning -------------------------------------------------------------------------
    def _controller(self) -> MPPI:
        c, task = self.config, self.task
        half = 0.5 * (task.action_high - task.action_low)
        sigma = torch.diag(torch.as_tensor(half ** 2, dtype=torch.float64))
        U = self.nominal if self.nominal is not None else torch.zeros(c.horizon, task.action_dim,
                                                                   dtype=torch.float64)
        return MPPI(self._dynamics, self._running_cost, task.state_dim, sigma, num_samples=c.samples,
                    horizon=c.horizon, lambda_=c.temperature, U_init=U,
                    u_min=torch.as_tensor(task.action_low, dtype=torch.float64),
                    u_max=torch.as_tensor(task.action_high, dtype=torch.float64))

    def _valid_action(self, state: np.ndarray, action: np.ndarray) -> np.ndarray:
        for scale in (1.0, 0.5, 0.25):
            a = self.task.clip_action(scale * action)
            if action_valid(self.task, state, a, self.world):
                return a
        return np.zeros(self.task.action_dim)

    def plan(self, start: np.ndarray, time_limit: float, seed: int = 0,
             max_extensions: int | None = None, clock: Callable[[], float] | None = None) -> PlanResult:
        """Up to `mppi.iterations` passes from `start` [S]: fewer when `time_limit` s (math.inf: no
        clock) run out or when `max_extensions` (model calls, `mppi.horizon` per pass) allow fewer; at
        least one pass. -> the first action of the optimised sequence. `clock`: what the time limit
        and `planning_time` are read from (s; default: wall clock, `time.perf_counter`)."""
        clock = clock or time.perf_counter
        t0 = clock()
        start = np.asarray(start, dtype=float)
        c = self.config
        n_passes = c.iterations if max_extensions is None else \
            max(1, min(c.iterations, max_extensions // c.horizon))
        with torch.random.fork_rng():
            torch.manual_seed(int(seed) % 2 ** 63)
            mppi = self._controller()
            x = torch.from_numpy(start)
            passes = 0
            while passes < n_passes and (passes == 0 or clock() - t0 < time_limit):
                mppi.command(x, shift_nominal_trajectory=False)
                passes += 1
            sequence = self.task.clip_action(mppi.U.numpy().copy())
        action = self._valid_action(start, sequence[0])
        self.nominal = torch.cat([mppi.U[1:], torch.zeros(1, self.task.action_dim, dtype=torch.float64)])
        full = rollout_plan(self.dynamics, start, sequence, self.obstacles)
        reached = bool(np.any(self.task.goal_distance(full, self.goal) <= self.task.goal_tolerance))
        planned = rollout_plan(self.dynamics, start, action[None], self.obstacles)
        return PlanResult(status="exact" if reached else "approximate", actions=action[None], planned_states=planned,
                          predicted_distance=float(self.task.goal_distance(full[-1], self.goal)),
                          planning_time=clock() - t0, tree_size=passes * c.samples,
                          stats={"passes": passes, "horizon": c.horizon,
                                 "extensions": passes * c.horizon})
