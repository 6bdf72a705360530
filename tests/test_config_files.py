"""Config files a user hands the package are read through `safe_yaml`: YAML aliases refused, size and
nesting bounded, and every value an error message shows is a bounded preview; each case one line, fast."""

import time

import pytest

from rope_planning.cli import plan_cmd
from rope_planning.cli.main import main
from rope_planning.errors import RopePlanningError
from rope_planning.learning.run_paths import claim_run_dir, run_info
from rope_planning.models.config import load_config
from rope_planning.planning.config import load_planner_config
from rope_planning.planning.kinematic_models import kinematic_models
from rope_planning.previews import name_list, preview
from rope_planning.safe_yaml import MAX_YAML_BYTES, YamlError, load_yaml_file, load_yaml_text
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task


def alias_bomb(key: str = "goal_bias") -> str:
    """'Billion laughs': 9 levels of 9 aliases each, 9^9 strings from a few hundred bytes."""
    lines = ['a: &a ["x","x","x","x","x","x","x","x","x"]']
    for prev, name in zip("abcdefgh", "bcdefghi"):
        lines.append(f"{name}: &{name} [" + ",".join([f"*{prev}"] * 9) + "]")
    return "\n".join(lines + [f"{key}: *i"]) + "\n"


@pytest.fixture()
def kinematic(monkeypatch):
    monkeypatch.setattr(plan_cmd, "load_models", lambda task, directory: kinematic_models(task))


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("scenes") / "dragging.json"
    generate_scene(make_task("dragging"), "free", 1).save(path)
    return path


def _one_line(capsys, argv, seconds=5.0):
    started = time.perf_counter()
    assert main(argv) == 1
    assert time.perf_counter() - started < seconds
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert len(err[0]) < 400, err[0][:400]
    return err[0]


def test_alias_bomb_in_plan_config_is_refused_at_once(kinematic, scene_file, tmp_path, capsys):
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(alias_bomb())
    assert len(bomb.read_bytes()) < 420
    line = _one_line(capsys, ["plan", "--scene", str(scene_file), "--config", str(bomb)])
    assert line == (f"rope-planning plan: error: planner config {bomb} line 1: YAML anchors and aliases "
                    f"(&name, *name) are not accepted; write the values out")


def test_alias_in_a_set_value_is_refused(kinematic, scene_file, capsys):
    line = _one_line(capsys, ["plan", "--scene", str(scene_file), "--set", "goal_bias=[&a [1, 2], *a, *a]"])
    assert "override 'goal_bias=[&a [1, 2], *a, *a]': YAML anchors and aliases" in line


@pytest.mark.parametrize("name, text, expected", [
    ("long.yaml", "goal_bias: [" + ",".join(["1"] * 1_500_000) + "]\n", "line 1: more than 200000 values"),
    ("deep.yaml", "goal_bias: " + "[" * 1_500_000 + "]" * 1_500_000 + "\n", "not valid YAML or JSON"),
    ("block.yaml", "".join(" " * i + f"k{i}:\n" for i in range(1200)), "line 51: nested deeper than 50 levels"),
    ("digits.yaml", "goal_bias: " + "9" * 3_000_000 + "\n", "line 1: a number of more than 1000 digits"),
    ("string.yaml", "planner: " + "R" * 3_000_000 + "\n", "unknown planner 'RRRRR"),
])
def test_three_megabyte_configs_get_one_line_quickly(kinematic, scene_file, tmp_path, capsys, name, text, expected):
    path = tmp_path / name
    path.write_text(text)
    assert 2_000_000 < path.stat().st_size < MAX_YAML_BYTES or name == "block.yaml"
    assert expected in _one_line(capsys, ["plan", "--scene", str(scene_file), "--config", str(path)])


def test_files_over_4_mb_and_binary_files_are_refused_before_parsing(kinematic, scene_file, tmp_path, capsys):
    huge = tmp_path / "huge.yaml"
    with huge.open("wb") as f:
        f.truncate(MAX_YAML_BYTES + 1)  # sparse
    line = _one_line(capsys, ["plan", "--scene", str(scene_file), "--config", str(huge)])
    assert f"{huge} holds 4.0 MB, more than the 4 MB" in line  # the CLI's own file argument check
    with pytest.raises(YamlError, match=r"huge.yaml: 4.0 MB, larger than a config can be \(4 MB\)$"):
        load_planner_config(huge)  # and the loader's, for callers of the library
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"goal_bias: 0.1\nplanner: \xff\xfe\n")
    line = _one_line(capsys, ["plan", "--scene", str(scene_file), "--config", str(binary)])
    assert line.endswith(f"planner config {binary} line 2: not text (UTF-8)")


def test_errors_show_a_bounded_preview(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("goal_bias: [" + ", ".join(map(str, range(1, 100_001))) + "]\n")
    with pytest.raises(RopePlanningError) as e:
        load_planner_config(path)
    assert str(e.value) == "planner setting search.goal_bias must be a finite number, got [1, 2, 3, 4, 5, ...]"
    path.write_text("".join(f"setting_{i}: 1\n" for i in range(1000)))
    with pytest.raises(RopePlanningError, match=r"^unknown planner setting\(s\): setting_0, setting_1, setting_10, "
                                                r"setting_100, setting_101 and 995 more \(known in planner config: "
                                                r"search, gate, recovery, trial, mppi\)$"):
        load_planner_config(path)
    with pytest.raises(RopePlanningError) as e:
        load_planner_config(None, ["planner=" + "x" * 10_000])
    assert str(e.value).startswith("unknown planner 'xxxx") and len(str(e.value)) < 200


def test_preview_never_walks_the_whole_value():
    value = ["x"] * 9
    for _ in range(9):  # 9^10 strings if expanded
        value = [value] * 9
    started = time.perf_counter()
    shown = preview(value)
    assert time.perf_counter() - started < 0.1 and len(shown) <= 60 and shown.startswith("[[[[...]")
    assert preview(list(range(10**6))) == "[0, 1, 2, 3, 4, ...]"
    assert preview(10**5000) == "<a 16610-bit integer>"
    assert preview({"a": 1, "b": [1, 2]}) == "{'a': 1, 'b': [1, 2]}"
    assert preview("nan") == "'nan'" and preview(2.5) == "2.5"
    assert name_list(["goal_bais"]) == "goal_bais"


def test_model_configs_refuse_aliases(tmp_path, capsys):
    path = tmp_path / "dyn.yaml"
    path.write_text("kind: dynamics\nhidden: &h [64, 64]\ntrain: {horizon: 3}\n")
    with pytest.raises(YamlError, match=f"^config {path} line 2: YAML anchors and aliases"):
        load_config("dynamics", path)
    path.write_text(alias_bomb("hidden"))
    line = _one_line(capsys, ["train", "dynamics", "--data", str(tmp_path), "--out", str(tmp_path / "run"),
                              "--config", str(path)])
    assert f"config {path} line 1: YAML anchors and aliases" in line
    line = _one_line(capsys, ["train", "dynamics", "--data", str(tmp_path), "--out", str(tmp_path / "run"),
                              "hidden=[&a 1, *a]"])
    assert "override 'hidden=[&a 1, *a]': YAML anchors and aliases" in line
    path.write_text("kind: dynamics\nhidden: [" + ", ".join(["'wide'"] * 5000) + "]\n")
    with pytest.raises(RopePlanningError) as e:
        load_config("dynamics", path)
    assert str(e.value) == "config hidden must be list[int], got ['wide', 'wide', 'wide', 'wide', 'wide', ...]"


def test_training_run_config_yaml_is_read_safely(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text(alias_bomb("config"))
    with pytest.raises(YamlError, match="config.yaml line 1: YAML anchors and aliases"):
        run_info(run)
    with pytest.raises(RopePlanningError, match="unreadable run config"):
        claim_run_dir(run, {"kind": "dynamics"})
    (run / "config.yaml").write_text("config: {kind: dynamics}\ntask: dragging\n")
    assert run_info(run) == {"config": {"kind": "dynamics"}, "task": "dragging"}


def test_safe_loader_reads_what_safe_load_reads():
    assert load_yaml_text("a: [1, 2.5, 'x&y*z', null, true]\nb: {c: 3e-4}\n", "t") == \
        {"a": [1, 2.5, "x&y*z", None, True], "b": {"c": "3e-4"}}
    assert load_yaml_text("", "t") is None
    with pytest.raises(YamlError, match=r"^t line 2: not valid YAML \("):
        load_yaml_text("a: [1,\n", "t")
    for shipped in ("dynamics", "classifier", "recovery"):
        assert load_config(shipped).kind == shipped
    with pytest.raises(YamlError, match="file not found"):
        load_yaml_file("/nonexistent/x.yaml")
