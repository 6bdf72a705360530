"""Progress lines name their clock (issue 22 item 1): a running attempt's heartbeat and every attempt line show
used/budget in the budget's own clock, with the wall seconds since the trial started beside it
("planning: 0.3/10 robot s (wall 0 s), 100 extensions, 0 rejected by the gate")."""

import re
import time

import numpy as np
import pytest
from fake_clock import unreachable_dragging

from rope_planning.cli import plan_cmd
from rope_planning.cli.main import main
from rope_planning.planning import PlannerConfig, TrialSpec, batched_rrt, ompl_planner, run_trial
from rope_planning.planning.config_parts import TrialConfig
from rope_planning.planning.kinematic_models import kinematic_models
from rope_planning.planning.methods import METHODS, Method
from rope_planning.planning.plan_result import PlanResult
from rope_planning.planning.trial_budget import make_budget
from rope_planning.planning.trial_clock import ExtensionsClock, RobotClock, WallClock

WALL = r"\(wall \d+ s\)"


class FakeCpu:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class BeatingPlanner:
    """Burns 0.3 fake CPU s, then reports one heartbeat and plans 3 dragging actions (1 robot s each)."""

    def __init__(self, cpu):
        self.cpu, self.heartbeat = cpu, None

    def plan(self, start, time_limit, seed=0, max_extensions=None, clock=None):
        self.cpu.t += 0.3
        if self.heartbeat is not None:
            self.heartbeat("100 extensions, 0 rejected by the gate")
        states = np.repeat(np.asarray(start, float)[None], 4, axis=0)
        return PlanResult("approximate", np.array([[0.03, 0.0], [0.0, 0.03], [-0.03, 0.0]]), states, 1.0, 0.3,
                          stats={"extensions": 100})


@pytest.fixture(scope="module")
def dragging():
    return unreachable_dragging()


def test_heartbeat_and_attempt_lines_show_robot_seconds_of_the_budget_and_wall_beside(dragging, monkeypatch):
    task, scene = dragging
    cpu = FakeCpu()
    planner = BeatingPlanner(cpu)
    monkeypatch.setitem(METHODS, "beating", Method("beating", "test planner", search=lambda ctx, d, g: planner))
    lines = []
    run_trial(task, scene, TrialSpec("beating", budget_s=10.0, config=PlannerConfig(max_replans=2)),
              kinematic_models(task), clock=RobotClock(cpu), progress=lines.append)
    assert re.fullmatch(rf"planning: 0\.3/10 robot s {WALL}, 100 extensions, 0 rejected by the gate", lines[0])
    assert re.fullmatch(r"attempt 1: approximate, planning 0\.3 robot s, tree 0, 3 actions -> distance [\d.]+ m, "
                        rf"recoveries 0, 3\.3/10 robot s {WALL}", lines[1]), lines[1]
    assert lines[2].startswith("planning: 3.6/10 robot s (wall ")
    assert planner.heartbeat == lines.append  # the budget's prefix is put back after each attempt
    assert not any(re.search(r"planning: \d+ s,", line) for line in lines)  # no bare wall seconds any more


def test_progress_note_of_each_clock():
    limits = TrialConfig(attempt_extensions=500, trial_extensions=20_000)
    robot = make_budget(RobotClock(lambda: 4.2), 10.0, limits)
    robot.wall, robot.wall0 = (lambda: 109.4), 100.0
    robot.clock.cpu0 = 0.0
    assert robot.progress_note() == "4.2/10 robot s (wall 9 s)"
    assert robot.planning_note(1.25) == "planning 1.2 robot s, "
    fake = iter([0.0, 7.5])
    wall = make_budget(WallClock(lambda: next(fake)), 60.0, limits)
    assert wall.progress_note() == "7.5/60 wall s"  # the budget's clock is the wall: one figure
    counted = make_budget(ExtensionsClock(), 0.0, limits)
    counted.extensions_used = 3100
    assert re.fullmatch(rf"3,100/20,000 extensions {WALL}", counted.progress_note())
    assert counted.planning_note(1.0) == ""


@pytest.mark.parametrize("search", ["RRT", "batched_rrt"])
def test_real_planners_heartbeat_through_the_budget(dragging, monkeypatch, search):
    """OMPL and the batched RRT, a heartbeat every iteration (HEARTBEAT_S = 0) on an extensions budget."""
    monkeypatch.setattr(ompl_planner, "HEARTBEAT_S", 0.0)
    monkeypatch.setattr(batched_rrt, "HEARTBEAT_S", 0.0)
    task, scene = dragging
    config = PlannerConfig(budget_kind="extensions", attempt_extensions=200, trial_extensions=400, max_replans=1,
                           planner=search)
    lines = []
    run_trial(task, scene, TrialSpec("no-classifier", budget_s=10.0, config=config), kinematic_models(task),
              progress=lines.append)
    beats = [line for line in lines if line.startswith("planning: ")]
    assert beats, lines
    for line in beats:
        assert re.fullmatch(rf"planning: [\d,]+/400 extensions {WALL}, [\d,]+ extensions, [\d,]+ rejected by the "
                            "gate", line), line
    assert re.search(rf"recoveries \d+, [\d,]+/400 extensions {WALL}$", [x for x in lines if "attempt" in x][0])


def test_plan_command_prints_the_clock_beside_its_budget(dragging, monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(plan_cmd, "load_models", lambda task, directory: kinematic_models(task))
    monkeypatch.setattr(ompl_planner, "HEARTBEAT_S", 0.0)
    task, scene = dragging
    path = tmp_path / "s.json"
    scene.save(path)
    started = time.monotonic()
    code = main(["plan", "--scene", str(path), "--method", "no-classifier", "--budget", "3", "--set",
                 "attempt_time_s=0.3", "max_replans=1"])
    out = capsys.readouterr()
    assert code == 0, out.err
    text = out.out + out.err
    assert re.search(rf"planning: \d+\.\d/3 robot s {WALL}, [\d,]+ extensions", text), text
    assert re.search(rf"attempt 1: \w+, planning \d+\.\d robot s, .* \d+\.\d/3 robot s {WALL}", text), text
    assert re.search(r"dragging / no-classifier: .* recoveries, \d+\.\d/3 robot s$", out.out.strip()), text
    assert time.monotonic() - started < 120


def test_benchmark_status_line_names_its_wall_clock(tmp_path, capsys):
    from rope_planning.shipped_files import shipped_path

    out = tmp_path / "run"
    assert main(["benchmark", "--suite", str(shipped_path("suites", "dragging_quick")), "--methods", "a",
                 "--trial", "noop", "--budget", "1", "--out", str(out), "--quiet"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert re.fullmatch(rf"{out}: 5/5 trials finished \(5 now, 0 before\) in \d+\.\d wall s; report: "
                        f"rope-planning report {out}", line), line


def test_demo_names_the_budget_clock(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(plan_cmd, "load_models", lambda task, directory: kinematic_models(task))
    code = main(["demo", "--out", str(tmp_path / "d"), "--tasks", "dragging", "--method", "no-classifier",
                 "--budget-clock", "extensions", "--set", "attempt_extensions=100", "trial_extensions=200",
                 "max_replans=1", "--quiet"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert re.search(r"^dragging: demo_dragging.json, \d+ obstacles, method no-classifier, budget 200 extensions$",
                     out, re.M), out
