"""Scene files: every key known, none given twice, both `kind`s from their fixed sets; each refusal one
line naming the key (through `Scene.load` and the CLI)."""

import json

import pytest

from rope_planning.cli.main import main
from rope_planning.geometry.obstacles import KINDS
from rope_planning.scenes import SCENE_KINDS, Scene, SceneError, generate_scene
from rope_planning.tasks import make_task


@pytest.fixture(scope="module")
def scene_text(tmp_path_factory):
    path = tmp_path_factory.mktemp("scenes") / "s.json"
    scene = generate_scene(make_task("dragging"), "cluttered", 1)
    scene.obstacles[0].extra = {"note": "kept", "colour": [1, 0, 0]}  # free-form: any keys
    scene.save(path)
    return path.read_text()


def _refused(tmp_path, text, name="bad.json"):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(SceneError) as e:
        Scene.load(path)
    message = str(e.value)
    assert "\n" not in message and len(message) < 400, message
    return path, message.removeprefix(f"{path}: ")


def test_a_saved_scene_with_names_and_extra_loads(scene_text, tmp_path):
    path = tmp_path / "ok.json"
    path.write_text(scene_text)
    scene = Scene.load(path)
    assert scene.kind == "cluttered" and scene.obstacles[0].extra["note"] == "kept"
    assert set(json.loads(scene_text)) == set(scene.to_dict())


def test_duplicate_keys_are_refused(scene_text, tmp_path):
    d = json.loads(scene_text)
    good_goal = json.dumps(d["goal"])
    # a bad goal followed by a good one: plain json.loads keeps the last, silently
    text = scene_text.replace('"goal": ', '"goal": [9.0, 9.0, 9.0], "goal": ', 1)
    assert json.loads(text)["goal"] == json.loads(good_goal)
    path, message = _refused(tmp_path, text)
    assert message == ("duplicate key 'goal' in one JSON object (each key may appear once; which value was "
                       "meant is unclear)")
    obstacle_dup = scene_text.replace('"kind": "box"', '"kind": "box", "kind": "cylinder"', 1)
    assert _refused(tmp_path, obstacle_dup)[1].startswith("duplicate key 'kind' in one JSON object")


@pytest.mark.parametrize("edit, expected", [
    (lambda d: d.update(goals=d["goal"]), "unknown field(s) goals (known: format, goal, kind, obstacles, seed, "
                                          "start, task, task_config)"),
    (lambda d: d["obstacles"][2].update(colour="red"), "obstacles[2]: unknown field(s) colour (known: extra, kind, "
                                                       "name, pos, size, yaw)"),
    (lambda d: d["task_config"].update(gravity=9.81), "task_config: unknown field(s) gravity (known: name, "
                                                      "options, rope, sim)"),
    (lambda d: d["task_config"]["rope"].update(lenght=0.5), "task_config.rope: unknown field(s) lenght (known: "),
    (lambda d: d.update({"x" * 100_000: 1}), "unknown field(s) xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx... (known: "),
    (lambda d: d.update(kind="handmade"), "kind: unknown scene kind 'handmade' (expected one of free, cluttered, "
                                          "blocked)"),
    (lambda d: d["obstacles"][0].update(kind="blob"), "obstacles[0].kind: unknown obstacle kind 'blob' (expected "
                                                      "one of box, cylinder, hook, "),
])
def test_unknown_keys_and_kinds_are_refused(scene_text, tmp_path, edit, expected):
    d = json.loads(scene_text)
    edit(d)
    assert _refused(tmp_path, json.dumps(d))[1].startswith(expected)


def test_kinds_are_the_fixed_sets():
    assert SCENE_KINDS == ("free", "cluttered", "blocked")
    assert {"box", "cylinder", "hook", "pocket", "ring"} <= set(KINDS)


def test_the_cli_refuses_in_one_line(scene_text, tmp_path, capsys):
    path = tmp_path / "dup.json"
    path.write_text(scene_text.replace('"goal": ', '"goal": [9.0, 9.0, 9.0], "goal": ', 1))
    html = tmp_path / "out.html"
    for command in (["view", "--scene", str(path), "--html", str(html)],
                    ["plan", "--scene", str(path), "--method", "no-classifier"]):
        assert main(command) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert err == [f"rope-planning {command[0]}: error: {path}: duplicate key 'goal' in one JSON object (each "
                       f"key may appear once; which value was meant is unclear)"]
    assert not html.exists()
