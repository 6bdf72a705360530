"""Shipped things by name (issue 22 item 4): `plan`/`view --scene demo_dragging` or `SUITE/scene_NNN`,
`--models dragging`, from any directory; a path that exists wins; an unknown name is one line listing the
shipped names; `rope-planning shipped` lists each shipped thing on one line."""

from __future__ import annotations

import json

import pytest

from rope_planning.cli import plan_cmd
from rope_planning.cli.main import build_parser, main
from rope_planning.planning.kinematic_models import kinematic_models
from rope_planning.scenes import generate_scene
from rope_planning.shipped_files import resolve_models, resolve_scene, shipped_items, shipped_path
from rope_planning.tasks import make_task

FAST = ["--budget-clock", "extensions", "--set", "attempt_extensions=100", "trial_extensions=200"]
SCENE_MISS = ("rope-planning plan: error: argument --scene: file not found: demo_nope (nor a shipped name: "
              "demo_dragging, demo_dual, or SUITE/scene_NNN of a shipped suite: dragging, dragging_quick, dual, "
              "dual_quick; see rope-planning shipped) (see rope-planning plan --help)")
MODELS_MISS = ("rope-planning plan: error: argument --models: models folder not found: draging (nor a shipped name: "
               "dragging, dual, or one run of them such as dragging/classifier; see rope-planning shipped) "
               "(see rope-planning plan --help)")


@pytest.fixture()
def elsewhere(tmp_path, monkeypatch):
    """A working directory with no data/ folder: names must resolve to the package's shipped files."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture()
def loaded_from(monkeypatch):
    """`plan` uses kinematic models; the list records the models folder each `plan` asked for."""
    asked: list = []

    def load(task, directory):
        asked.append(directory)
        return kinematic_models(task)
    monkeypatch.setattr(plan_cmd, "load_models", load)
    return asked


def test_plan_takes_a_shipped_scene_and_models_by_name_from_another_directory(elsewhere, loaded_from, capsys):
    assert main(["plan", "--scene", "demo_dragging", "--models", "dragging", "--method", "no-classifier",
                 "--record", "r.json", "--quiet", *FAST]) == 0
    record = json.loads((elsewhere / "r.json").read_text())
    assert record["scene_file"] == str(shipped_path("scenes", "demo_dragging.json"))
    assert loaded_from == [shipped_path("models", "dragging")]
    assert capsys.readouterr().out.startswith("dragging / no-classifier: ")


def test_plan_takes_a_scene_of_a_shipped_suite_by_name(elsewhere, loaded_from):
    assert main(["plan", "--scene", "dual_quick/scene_001", "--method", "no-classifier", "--record", "r.json",
                 "--quiet", *FAST]) == 0
    record = json.loads((elsewhere / "r.json").read_text())
    assert record["scene_file"] == str(shipped_path("suites", "dual_quick", "scene_001.json"))
    assert record["task"] == "dual" and loaded_from == [None]  # no --models: the task's shipped default


def test_view_takes_a_shipped_scene_by_name_from_another_directory(elsewhere, capsys):
    assert main(["view", "--scene", "demo_dual", "--html", "d.html"]) == 0
    assert (elsewhere / "d.html").stat().st_size > 10_000
    out = capsys.readouterr().out
    assert out.startswith("wrote d.html (") and f"dual scene {shipped_path('scenes', 'demo_dual.json')}, " in out


def test_an_unknown_name_is_one_line_listing_the_shipped_names(elsewhere, capsys):
    assert main(["plan", "--scene", "demo_nope"]) == 1
    assert main(["plan", "--scene", "demo_dragging", "--models", "draging"]) == 1
    captured = capsys.readouterr()
    assert captured.err.splitlines() == [SCENE_MISS, MODELS_MISS] and captured.out == ""
    assert main(["view", "--scene", "dragging_quick/scene_999", "--html", "x.html"]) == 1
    assert "file not found: dragging_quick/scene_999 (nor a shipped name" in capsys.readouterr().err
    assert not (elsewhere / "x.html").exists()


def test_a_path_that_exists_wins_over_a_shipped_name(elsewhere):
    generate_scene(make_task("dual"), "cluttered", 3).save(elsewhere / "demo_dragging")  # a file named like one
    (elsewhere / "dragging").mkdir()
    assert resolve_scene("demo_dragging") == elsewhere.joinpath("demo_dragging").relative_to(elsewhere)
    assert resolve_models("dragging").resolve() == elsewhere / "dragging"
    args = build_parser().parse_args(["plan", "--scene", "demo_dragging", "--models", "dragging"])
    assert (args.scene.resolve(), args.models.resolve()) == (elsewhere / "demo_dragging", elsewhere / "dragging")
    # a name with ".json" and a run of a shipped models folder resolve too; ".." never climbs out of shipped/
    assert resolve_scene("demo_dual.json") == shipped_path("scenes", "demo_dual.json")
    assert resolve_models("dual/recovery") == shipped_path("models", "dual", "recovery")
    with pytest.raises(Exception, match="file not found: ../scenes/demo_dual"):
        resolve_scene("../scenes/demo_dual")


def test_benchmark_models_takes_a_shipped_name(elsewhere):
    args = build_parser().parse_args(["benchmark", "--suite", "dragging_quick", "--methods", "no-classifier",
                                      "--models", "dual", "--out", "b"])
    assert args.models == shipped_path("models", "dual")


def test_shipped_lists_each_shipped_thing_on_one_line(elsewhere, capsys):
    assert main(["shipped"]) == 0
    lines = capsys.readouterr().out.splitlines()
    items = shipped_items()
    assert lines[0].split() == ["NAME", "KIND", "WHAT", "PATH"] and len(lines) == len(items) + 2
    for line, item in zip(lines[1:], items):
        assert line.split()[:2] == [item.name, item.kind] and line.endswith(f"  {item.path}") and item.path.exists()
    kinds = {(i.name, i.kind) for i in items}
    assert {("demo_dragging", "scene"), ("demo_dual", "scene"), ("dragging_quick", "suite"),
            ("dragging", "models"), ("dual", "models")} <= kinds
    assert lines[-1] == ("names are taken by scene: plan/view --scene; suite: benchmark --suite; "
                         "models: plan/benchmark --models, evaluate RUN (NAME/dynamics ...)")


def test_evaluate_takes_a_shipped_run_by_name(elsewhere):
    args = build_parser().parse_args(["evaluate", "recovery", "dragging/recovery", "--data", "d",
                                      "--dynamics", "dragging/dynamics", "--classifier", "dual/classifier"])
    assert (args.run, args.dynamics, args.classifier) == (
        shipped_path("models", "dragging", "recovery"), shipped_path("models", "dragging", "dynamics"),
        shipped_path("models", "dual", "classifier"))
    args = build_parser().parse_args(["evaluate", "dynamics", "no_such_run", "--data", "d"])
    assert str(args.run) == "no_such_run"  # not a name either: the command reports the missing run itself
