"""`rope-planning check physics` (was scripts/physics_check.py): one JSON line per (task, setting, seed),
then the worst over the seeds; scene seeds seed * 10000 + k; bad flags are one line and exit 1."""

import json

from rope_planning.cli.main import main


def _lines(capsys) -> list[dict]:
    return [json.loads(line) for line in capsys.readouterr().out.splitlines()]


def test_check_physics_prints_each_seed_then_the_worst(capsys):
    assert main(["check", "physics", "--actions", "25", "--tasks", "dragging", "--seed", "0", "1"]) == 0
    first, second, worst = _lines(capsys)
    assert (first["task"], first["seed"], first["actions"]) == ("dragging", 0, 25)
    assert second["seed"] == 1 and worst["worst_over_seeds"] and worst["seeds"] == [0, 1]
    # a fresh scene every 20 actions: seeds 0, 20 for seed 0 and 10000, 10020 for seed 1
    assert first["stretch_max_scene_seed"] in (0, 20) and second["stretch_max_scene_seed"] in (10000, 10020)
    assert first["nan"] == second["nan"] == 0 and first["stretch_max"] < 0.05  # the shipped chain rope
    assert worst["actions"] == 50 and worst["dropped"] == first["dropped"] + second["dropped"]
    top = max((first, second), key=lambda r: r["stretch_max"])
    assert (worst["stretch_max"], worst["stretch_max_seed"]) == (top["stretch_max"], top["seed"])
    assert "actions_per_s" in first and first["actions_per_s"] > 0


def test_check_physics_one_seed_prints_no_worst_line_and_repeats_itself(capsys):
    assert main(["check", "physics", "--actions", "3", "--tasks", "dual"]) == 0
    (once,) = _lines(capsys)
    assert main(["check", "physics", "--actions", "3", "--tasks", "dual"]) == 0
    (again,) = _lines(capsys)
    once.pop("actions_per_s"), again.pop("actions_per_s")
    assert once == again and once["task"] == "dual" and "worst_over_seeds" not in once


def test_check_physics_refuses_bad_flags_in_one_line(capsys):
    assert main(["check", "physics", "--tasks", "dragging,nope"]) == 1
    err = capsys.readouterr().err.strip()
    assert err == ("rope-planning check physics: error: argument --tasks: unknown task 'nope' (choose from "
                   "dragging, dual) (see rope-planning check physics --help)")
    assert main(["check", "physics", "--actions", "0"]) == 1
    assert "--actions: must be at least 1" in capsys.readouterr().err
    assert main(["check"]) == 1
    assert capsys.readouterr().out == ""
