"""What a benchmark run asks for (`BenchmarkRequest`) and the trials it makes (`plan_trials`): every
(scene, method) pair of a suite, each a `TrialJob` with the scene's `trial_seed`, shared by all methods."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from rope_planning.benchmark.suites import Suite
from rope_planning.benchmark.trial_functions import TrialFunction
from rope_planning.benchmark.trial_job import TrialJob
from rope_planning.errors import RopePlanningError

if TYPE_CHECKING:  # the planner is imported where trials are planned, so `report` starts without it
    from rope_planning.planning.config import PlannerConfig


def trial_seed(seed: int, scene_index: int) -> int:
    """The seed of every method's trial on scene `scene_index`: methods share it (paired comparison)."""
    return int(np.random.SeedSequence([seed, scene_index]).generate_state(1)[0] & 0x7FFFFFFF)


def plan_trials(suite: Suite, methods: Sequence[str], budget_s: float, seed: int, max_scenes: int | None = None,
                config: PlannerConfig | None = None) -> list[TrialJob]:
    """All (scene, method) trials, scene-major, so a partial run covers whole scenes first; each with
    the run's `budget_s` and `config` and the scene's `trial_seed`."""
    from rope_planning.planning.config import PlannerConfig
    from rope_planning.planning.trial_spec import TrialSpec

    n = len(suite) if max_scenes is None else min(max_scenes, len(suite))
    config = config or PlannerConfig()
    jobs = []
    for i in range(n):
        path = suite.scene_files[i]
        text = path.read_text()
        for method in methods:
            jobs.append(TrialJob(task=suite.task, scene_id=suite.scene_ids[i], scene_path=str(path.resolve()),
                                 scene_json=text, spec=TrialSpec(method, float(budget_s), trial_seed(seed, i), config)))
    return jobs


@dataclasses.dataclass(frozen=True)
class BenchmarkRequest:
    """What a benchmark run asks for: every (scene, method) trial of `suite` (its first `max_scenes`)
    with `trial_fn` (named `trial_function_name` in the run header), `budget_s` and the run `seed`."""

    suite: Suite
    methods: tuple[str, ...]
    trial_fn: TrialFunction
    trial_function_name: str
    budget_s: float = 180.0
    seed: int = 0
    max_scenes: int | None = None

    def check(self) -> None:
        """Refuse, in one line, what cannot be run (before any folder is touched)."""
        if not self.methods:
            raise RopePlanningError("no methods given")
        if len(set(self.methods)) != len(self.methods):
            raise RopePlanningError("a method is listed twice")
        if not self.budget_s >= 0 or self.budget_s == float("inf"):
            raise RopePlanningError(f"budget must be a finite number of seconds >= 0, got {self.budget_s}")

    def jobs(self) -> list[TrialJob]:
        return plan_trials(self.suite, self.methods, self.budget_s, self.seed, self.max_scenes,
                           self.trial_fn.planner_config())

    def header(self, n_jobs: int) -> dict[str, Any]:
        """The run header's fixed settings (`run_header.merge_header`) for `n_jobs` trials."""
        suite = self.suite
        return {
            "task": suite.task,
            "suite": str(suite.path.resolve()),
            "suite_name": suite.name,
            "suite_id": suite.suite_id,
            "methods": list(self.methods),
            "n_scenes": n_jobs // len(self.methods),
            "budget_s": float(self.budget_s),
            "budget_clock": str(self.trial_fn.budget_clock),
            "seed": self.seed,
            "trial_function": self.trial_function_name,
            "trial_config": self.trial_fn.describe(suite.task),
        }
