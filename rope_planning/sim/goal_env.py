"""`GoalRopeEnv`: `RopeEnv` in gymnasium's goal-conditioned form (the convention of gymnasium-robotics'
`GoalEnv`, which HER-style learners rely on).

Observation: `{"observation": state [S], "achieved_goal": the rope's goal point [3], "desired_goal": the
goal [3]}` (float64, m; `gym_spaces.goal_observation_space`). Reward: `compute_reward(achieved_goal,
desired_goal, info)`, vectorised over any leading batch shape, so that goals can be relabelled after the fact:
"sparse" (default) -1.0 while the goal point is farther than the task's goal tolerance, 0.0 within it; "dense"
minus the distance (m), the flat env's reward. Distances are the task's own (dragging: in the table plane).
Made by `gymnasium.make("rope_planning/Dragging-v0", goal_conditioned=True, reward_type="sparse")`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rope_planning.sim.env_options import EnvOptions
from rope_planning.sim.gym_spaces import goal_observation_space
from rope_planning.sim.rope_env import RopeEnv
from rope_planning.tasks.base import Task

REWARD_TYPES = ("sparse", "dense")


class GoalRopeEnv(RopeEnv):
    """A `RopeEnv` whose observation is a goal-conditioned `Dict` and whose reward is `compute_reward`.

    `step` adds `info["is_success"]` (goal point within tolerance; the same as `terminated`)."""

    def __init__(self, task: Task, scene: Any | None = None, options: EnvOptions | None = None,
                 reward_type: str = "sparse", **keywords: Any):
        if reward_type not in REWARD_TYPES:
            raise ValueError(f"reward_type must be one of {', '.join(REWARD_TYPES)}, got {reward_type!r}")
        self.reward_type = reward_type
        super().__init__(task, scene, options, **keywords)
        self.observation_space = goal_observation_space(task)

    def goal_observation(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """The Dict observation of `state` [S] and the current goal."""
        return {"observation": np.asarray(state, dtype=np.float64),
                "achieved_goal": np.asarray(self.task.goal_point(state), dtype=np.float64),
                "desired_goal": np.asarray(self.goal, dtype=np.float64).copy()}

    def reset(self, scene: Any | None = None, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        state, info = super().reset(scene=scene, seed=seed, options=options)
        return self.goal_observation(state), info

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        state, _, terminated, truncated, info = super().step(action)
        obs = self.goal_observation(state)
        info["is_success"] = bool(terminated)
        return obs, float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)), terminated, \
            truncated, info

    def goal_distance(self, achieved_goal: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
        """[..., 3], [..., 3] -> [...] distance (m) as the task measures it (in the plane for a planar goal);
        NaN (a diverged rope) reads as infinitely far."""
        d = np.asarray(achieved_goal, dtype=np.float64) - np.asarray(desired_goal, dtype=np.float64)
        if self.task.goal_planar:
            d = d[..., :2]
        dist = np.linalg.norm(d, axis=-1)
        return np.where(np.isnan(dist), np.inf, dist)

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray:
        """[..., 3], [..., 3], info (unused; a dict or an array of dicts) -> [...] float64 rewards: sparse
        -(distance > goal tolerance), dense -distance (m)."""
        dist = self.goal_distance(achieved_goal, desired_goal)
        if self.reward_type == "dense":
            return -dist
        return (dist <= self.task.goal_tolerance).astype(np.float64) - 1.0
