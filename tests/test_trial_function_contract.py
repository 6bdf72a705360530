"""One trial-function contract (`TrialFunction`): the registry's names, a plain function wrapped with the
defaults, a `TrialFunctionBase` subclass overriding what it needs, and one-line refusals of the rest."""

import pytest

from rope_planning.benchmark.trial_functions import (BUILTIN_TRIALS, TRIAL_FUNCTIONS, FunctionTrial, PlannerTrial,
                                                     TrialFunction, TrialFunctionBase, as_trial_function, noop_trial,
                                                     resolve_trial_function, synthetic_trial)
from rope_planning.errors import RopePlanningError
from rope_planning.planning import PlannerConfig, TrialSpec


def plain(task_name, scene_path, method, budget_s, seed):
    return {"args": [task_name, scene_path, method, budget_s, seed], "final_distance": 0.0}


class _Half:
    """The old duck-typed shape: callable with a `describe`, but not the whole contract."""

    def __call__(self, *args):
        return plain(*args)

    def describe(self, task_name):
        return {"x": 1}


class _Described(TrialFunctionBase):
    budget_clock = "extensions"

    def __call__(self, *args):
        return plain(*args)

    def describe(self, task_name):
        return {"task": task_name}


def test_the_registry_names_the_builtin_trial_functions():
    assert BUILTIN_TRIALS == tuple(TRIAL_FUNCTIONS) == ("planner", "synthetic", "noop")
    config = PlannerConfig(budget_kind="extensions", goal_bias=0.3)
    planner = resolve_trial_function("planner", "M", config, "cpu")
    assert planner == PlannerTrial("M", config, "cpu") and isinstance(planner, TrialFunction)
    assert planner.planner_config() is config and planner.budget_clock == "extensions"
    assert resolve_trial_function("planner").planner_config() == PlannerConfig()
    assert resolve_trial_function("synthetic") == FunctionTrial(synthetic_trial)
    assert resolve_trial_function("noop") == FunctionTrial(noop_trial)


def test_a_plain_function_gets_the_defaults():
    fn = resolve_trial_function(f"{__name__}:plain")
    assert fn == FunctionTrial(plain) and isinstance(fn, TrialFunction)
    assert fn.budget_clock == "wall" and fn.planner_config() == PlannerConfig(budget_kind="wall")
    assert fn.describe("dragging") == {} and fn.check_methods(["any", "name"]) is None
    spec = TrialSpec("m", 2.5, 7, fn.planner_config())
    assert fn.run_spec("dragging", "s.json", spec)["args"] == ["dragging", "s.json", "m", 2.5, 7]
    assert as_trial_function(plain) == fn and as_trial_function(fn) is fn


def test_a_subclass_overrides_what_it_needs():
    fn = as_trial_function(_Described())
    assert fn.budget_clock == "extensions" and fn.planner_config().trial.budget_kind == "extensions"
    assert fn.describe("dual") == {"task": "dual"}
    assert fn.run_spec("dual", "s.json", TrialSpec("m", 1.0, 3, fn.planner_config()))["args"][2:] == ["m", 1.0, 3]


def test_what_breaks_the_contract_is_refused_in_one_line():
    with pytest.raises(RopePlanningError, match=r"^trial function <.*_Half object at .*> is neither a function "
                                                r"fn\(task, scene_path, method, budget_s, seed\) nor a TrialFunction"):
        as_trial_function(_Half())
    with pytest.raises(RopePlanningError, match=r"^unknown trial function 'nope' \(expected one of planner, "
                                                r"synthetic, noop or MODULE:FUNCTION\)$"):
        resolve_trial_function("nope")
    with pytest.raises(RopePlanningError, match=r"^cannot load trial function 'no_such_module_x:f': No module"):
        resolve_trial_function("no_such_module_x:f")
    with pytest.raises(RopePlanningError, match=r"^trial function 'math:pi' is not callable$"):
        resolve_trial_function("math:pi")
