"""Classifier-gated kinodynamic planning with execution, recovery and replanning.

Public API: `run_trial` (plan, execute, recover, replan one scene) -> `TrialRecord`; `PlannerConfig`;
the method registry (`method_names`, `make_method`); `check_problem`. OMPL is imported only when an
OMPL planner is built.
"""

from rope_planning.planning.config import PLANNER_NAMES, PlannerConfig
from rope_planning.planning.methods import METHODS, Method, make_method, method_names, register_method
from rope_planning.planning.plan_result import PlanResult
from rope_planning.planning.problem_checks import check_problem, goal_bounds
from rope_planning.planning.trial import PlanningAttempt, RecoveryEvent, TrialRecord, TrialTrace, run_trial

__all__ = ["METHODS", "PLANNER_NAMES", "Method", "PlanResult", "PlannerConfig", "PlanningAttempt", "RecoveryEvent",
           "TrialRecord", "TrialTrace", "check_problem", "goal_bounds", "make_method", "method_names",
           "register_method", "run_trial"]
