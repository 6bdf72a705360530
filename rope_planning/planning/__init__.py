"""Classifier-gated kinodynamic planning with execution, recovery and replanning.

Public API: `run_trial` (plan, execute, recover, replan one scene as a `TrialSpec` asks: method,
budget, seed, planner settings) -> `TrialRecord`; `PlannerConfig` (composed of SearchConfig,
GateConfig, RecoveryPolicyConfig, TrialConfig, MppiConfig) and `load_planner_config` (file + key=value
overrides); the budget clocks (`make_clock`, planning/trial_clock.py); the method registry
(`method_names`, `make_method`); `check_problem`. OMPL is imported only when an OMPL planner is built.
"""

from rope_planning.planning.config import PlannerConfig, load_planner_config
from rope_planning.planning.config_parts import (PLANNER_NAMES, GateConfig, MppiConfig, RecoveryPolicyConfig,
                                                 SearchConfig, TrialConfig)
from rope_planning.planning.methods import METHODS, Method, make_method, method_names, register_method
from rope_planning.planning.plan_result import PlanResult
from rope_planning.planning.problem_checks import check_problem, goal_bounds
from rope_planning.planning.trial import PlanningAttempt, RecoveryEvent, TrialRecord, TrialTrace, run_trial
from rope_planning.planning.trial_clock import (CLOCK_KINDS, ExtensionsClock, RobotClock, TrialClock, WallClock,
                                                make_clock)
from rope_planning.planning.trial_spec import TrialSpec

__all__ = ["CLOCK_KINDS", "METHODS", "PLANNER_NAMES", "ExtensionsClock", "GateConfig", "Method", "MppiConfig",
           "PlanResult", "PlannerConfig", "PlanningAttempt", "RecoveryEvent", "RecoveryPolicyConfig", "RobotClock",
           "SearchConfig", "TrialClock", "TrialConfig", "TrialRecord", "TrialSpec", "TrialTrace", "WallClock",
           "check_problem", "goal_bounds", "load_planner_config", "make_clock", "make_method", "method_names",
           "register_method", "run_trial"]
