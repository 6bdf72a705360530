"""What one planning attempt returns, shared by the OMPL planners and MPPI."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rope_planning.geometry.obstacles import Obstacle
from rope_planning.models.interfaces import DynamicsModel

# exact: a path predicted to reach the goal; approximate: the path to the tree state nearest the goal;
# not_progressing: the gate rejected too many extensions in a row; no_solution: nothing to execute
PLAN_STATUSES = ("exact", "approximate", "not_progressing", "no_solution")


@dataclass
class PlanResult:
    status: str
    actions: np.ndarray  # [K, A] task actions to execute open loop
    planned_states: np.ndarray  # [K + 1, S] predicted states along them, starting at the start state
    predicted_distance: float  # m, predicted goal distance at the end of the plan
    planning_time: float  # s
    tree_size: int = 0  # vertices in the search tree (MPPI: sampled rollouts)
    tree_edges: np.ndarray | None = None  # [E, 2, 3] sample of tree edges as goal-point segments (m)
    stats: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.status not in PLAN_STATUSES:
            raise ValueError(f"unknown plan status {self.status!r}")


def rollout_plan(dynamics: DynamicsModel, start: np.ndarray, actions: np.ndarray,
            obstacles: list[Obstacle] | None = None) -> np.ndarray:
    """Predicted states [K + 1, S] of actions [K, A] from `start` [S]."""
    states = [np.asarray(start, dtype=float)]
    for a in np.asarray(actions, dtype=float):
        states.append(np.asarray(dynamics.predict(states[-1][None], a[None], obstacles), dtype=float)[0])
    return np.stack(states)


def sample_tree_edges(points: np.ndarray, pairs: list[tuple[int, int]], keep: int,
                      rng: np.random.Generator) -> np.ndarray:
    """Segments [E, 2, 3] between `points` [V, 3] for at most `keep` randomly chosen (parent, child) pairs."""
    if not pairs:
        return np.zeros((0, 2, 3))
    idx = np.asarray(pairs, dtype=int)
    if len(idx) > keep:
        idx = idx[rng.choice(len(idx), keep, replace=False)]
    return np.stack([points[idx[:, 0]], points[idx[:, 1]]], axis=1)
