"""Budget clocks (planning/trial_clock.py): the robot clock counts planning CPU plus each action's
nominal duration, exactly; sleeping or another busy thread does not count; the planners' attempt
limits read the trial's clock; an extensions budget gives the same record, byte for byte."""

import json
import math
import threading
import time

import numpy as np
import pytest
from fake_clock import unreachable_dragging

from rope_planning.planning import PlannerConfig, SearchConfig, TrialSpec, run_trial
from rope_planning.planning.kinematic_models import ConstantClassifier, kinematic_models
from rope_planning.planning.methods import METHODS, Method
from rope_planning.planning.plan_result import PlanResult
from rope_planning.planning.trial_clock import ExtensionsClock, RobotClock, WallClock, make_clock
from rope_planning.tasks import make_task


class FakeCpu:
    """A CPU-seconds counter that moves only when told (`burn`)."""

    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t

    def burn(self, seconds):
        self.t += seconds


class FixedPlanner:
    """Every attempt: `burn()` (CPU the planning costs), then the same `actions` [K, A]."""

    def __init__(self, task, actions, burn):
        self.task, self.actions, self.burn = task, np.asarray(actions, float), burn
        self.calls = []

    def plan(self, start, time_limit, seed=0, max_extensions=None, clock=None):
        clock = clock or time.perf_counter
        t0 = clock()
        self.calls.append((time_limit, max_extensions))
        self.burn()
        states = np.repeat(np.asarray(start, float)[None], len(self.actions) + 1, axis=0)
        return PlanResult("approximate", self.actions.copy(), states, 1.0, clock() - t0,
                          stats={"extensions": 100})


@pytest.fixture(scope="module")
def dragging():
    return unreachable_dragging()


def _with_planner(monkeypatch, planner):
    """Register method "fixed" that plans with `planner` (restored after the test)."""
    monkeypatch.setitem(METHODS, "fixed", Method("fixed", "test planner", search=lambda ctx, dyn, gate: planner))


def test_robot_clock_counts_planning_cpu_plus_nominal_execution_exactly(dragging, monkeypatch):
    """Each attempt burns 0.25 CPU s and plans 3 dragging actions of 1 s each: 3.25 s per attempt on a
    10 s budget. The simulation's own CPU (here: any real CPU) is not counted."""
    task, scene = dragging
    cpu = FakeCpu()
    planner = FixedPlanner(task, [[0.03, 0.0], [0.0, 0.03], [-0.03, 0.0]], lambda: cpu.burn(0.25))
    _with_planner(monkeypatch, planner)
    record = run_trial(task, scene, TrialSpec("fixed", budget_s=10.0, config=PlannerConfig()), kinematic_models(task),
                       clock=RobotClock(cpu))
    assert record.budget_clock == "robot" and record.stop_reason == "budget"
    assert [a.started_at for a in record.attempts] == [0.0, 3.25, 6.5, 9.75]
    assert [a.planning_time for a in record.attempts] == [0.25] * 4
    assert [a.executed for a in record.attempts] == [3, 3, 3, 0]  # budget gone after the 4th plan
    assert [a.execution_time for a in record.attempts] == [3.0, 3.0, 3.0, 0.0]
    assert (record.time_spent, record.planning_time, record.execution_time) == (10.0, 1.0, 9.0)
    assert len(record.executed_actions) == 9 and record.extensions_used == 400
    # the planner's attempt limit comes from the same clock: attempt_time_s, or the budget left - reserve
    assert [c[0] for c in planner.calls] == [10.0 - 2.0, 6.75 - 2.0, 3.5 / 2, 0.25 / 2]


def test_recovery_scoring_counts_as_planning(dragging, monkeypatch):
    task, scene = dragging
    cpu = FakeCpu()
    models = kinematic_models(task, p_reliable=0.0)  # every extension rejected: not progressing, recover
    scorer = models.recovery.recovery_probability

    def slow_scoring(*args, **kwargs):
        cpu.burn(0.5)
        return scorer(*args, **kwargs)

    monkeypatch.setattr(models.recovery, "recovery_probability", slow_scoring)
    spec = TrialSpec("classifier+recovery", budget_s=100.0, config=PlannerConfig(max_replans=2))
    record = run_trial(task, scene, spec, models, clock=RobotClock(cpu))
    assert record.n_recoveries == 2 and record.stop_reason == "max_replans"
    assert [a.planning_time for a in record.attempts] == [0.5, 0.5]  # OMPL itself burns no fake CPU
    assert record.execution_time == 2.0 and record.time_spent == 3.0


def test_dual_action_lasts_its_displacement_at_a_tenth_of_a_metre_per_second():
    task = make_task("dual")
    state = np.zeros(task.state_dim)
    assert task.action_robot_seconds(state, np.array([0.1, 0, 0, 0, 0, 0])) == pytest.approx(1.0)
    assert task.action_robot_seconds(state, np.array([0.03, 0.04, 0, 0, 0.02, 0])) == pytest.approx(0.5)
    assert task.action_robot_seconds(state, np.zeros(6)) == 0.0
    assert task.action_robot_seconds(state, np.array([1.0, 0, 0, 0, 0, 0])) == pytest.approx(1.0)  # clipped
    assert make_task("dragging").action_robot_seconds(np.zeros(33), np.array([0.01, 0.0])) == 1.0


def test_sleeping_and_other_busy_threads_do_not_count_on_the_robot_clock():
    """What a loaded machine does to a trial: its thread waits (here: sleeps) while another thread
    runs. The robot clock counts this thread's CPU only; the wall clock counts the wait."""
    robot, wall = make_clock("robot"), make_clock("wall")
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            pass

    busy = threading.Thread(target=spin)
    busy.start()
    try:
        time.sleep(0.4)
    finally:
        stop.set()
        busy.join()
    assert wall.now() >= 0.4
    assert robot.now() < 0.1  # measured: ~0.001 s (the thread slept)


def test_simulation_cpu_is_replaced_by_the_nominal_duration():
    clock = RobotClock()
    burned, cost = clock.execute(lambda: sum(i * i for i in range(300_000)), nominal_s=1.0)
    assert cost == 1.0 and clock.simulation_cpu > 0
    assert clock.now() == pytest.approx(1.0, abs=0.05)
    wall = WallClock(iter([0.0, 1.0, 3.5, 4.0]).__next__)
    assert wall.execute(lambda: None, nominal_s=1.0) == (None, 2.5) and wall.now() == 4.0
    ext = ExtensionsClock()
    ext.execute(lambda: None, nominal_s=0.5)
    assert ext.now() == 0.5 and not ext.timed


def test_ompl_attempt_limit_reads_the_given_clock(dragging):
    """OMPL's termination condition is built from the clock passed to `plan`: 0.01 s per reading and a
    1 s limit stop the search after about 100 readings (one per OMPL iteration), whatever the wall clock."""
    from rope_planning.planning.ompl_planner import OmplPlanner
    from rope_planning.planning.transition_gates import ClassifierGate

    task, scene = dragging
    models = kinematic_models(task)
    gate = ClassifierGate(ConstantClassifier(task.name, 0.9), scene.obstacles, 0.5)
    planner = OmplPlanner(task, scene.obstacles, scene.goal, models.dynamics, gate, SearchConfig())
    ticks = iter(np.arange(0.0, 1e6, 0.01))
    result = planner.plan(scene.start, 1.0, seed=0, clock=lambda: float(next(ticks)))
    assert result.status in ("approximate", "no_solution")
    assert 1.0 <= result.planning_time <= 1.1
    assert 50 <= result.stats["extensions"] <= 110


def test_extensions_budget_gives_the_same_record_byte_for_byte(dragging):
    task, scene = dragging
    config = PlannerConfig(budget_kind="extensions", attempt_extensions=400, trial_extensions=1200)

    def record():
        models = kinematic_models(task)
        models.classifier = ConstantClassifier(task.name, 0.9)
        return json.dumps(run_trial(task, scene, TrialSpec("classifier", seed=4, config=config), models).to_dict())

    first = record()
    assert record() == first
    d = json.loads(first)
    assert d["budget_clock"] == "extensions" and d["time_spent"] is None and d["planning_time"] is None
    assert all(a["started_at"] is None and a["planning_time"] is None for a in d["attempts"])
    assert d["extensions_used"] == 1200
    assert d["execution_time"] == len(d["executed_actions"]) * 1.0  # nominal: clock-independent


def test_a_clock_of_another_kind_is_refused(dragging):
    task, scene = dragging
    with pytest.raises(ValueError, match="wall clock"):
        run_trial(task, scene, TrialSpec("no-classifier", config=PlannerConfig()), kinematic_models(task),
                  clock=WallClock())
    with pytest.raises(ValueError, match="unknown budget clock"):
        make_clock("cpu")
    assert PlannerConfig(budget_kind="time").trial.budget_kind == "wall"  # older configs and run headers
    assert math.isfinite(make_clock("robot", threads=4).now())
