"""Errors before work (issue 22 item 7): an output's extension and its folder are checked while the command line
is parsed, before anything is loaded, computed or written; `--mkdir` creates a missing folder on request."""

import json

import pytest

from rope_planning.cli.main import main
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("first_hour") / "s.json"
    generate_scene(make_task("dragging"), "cluttered", 0).save(path)
    return path


@pytest.fixture
def run_dir(tmp_path):
    """A two-method run of 2 scenes that `report` can summarise."""
    run = tmp_path / "run"
    run.mkdir()
    lines = [{"scene": f"s{i}", "method": m, "record": {"method": m, "final_distance": d, "success": d <= 0.05,
                                                      "time_spent": 1.0, "recoveries": [], "attempts": []}}
             for i, (a, b) in enumerate([(0.01, 0.2), (0.3, 0.02)]) for m, d in (("no-classifier", a), ("x", b))]
    (run / "trials.jsonl").write_text("".join(json.dumps(e) + "\n" for e in lines))
    return run


def _one_line(capsys, command):
    out = capsys.readouterr()
    assert out.err.count("\n") == 1, out.err
    assert out.err.startswith(f"rope-planning {command}") and ": error: " in out.err
    return out


@pytest.mark.parametrize("flag, name, allowed", [
    ("--plot", "x.jpg", ".png, .svg or .pdf"), ("--trend-plot", "t.gif", ".png, .svg or .pdf"),
    ("--time-plot", "t", ".png, .svg or .pdf"), ("--html", "r.htm", ".html"), ("--csv", "t.tsv", ".csv"),
    ("--scene-csv", "s.txt", ".csv"), ("--json", "r.yaml", ".json"),
])
def test_report_refuses_a_wrong_extension_before_printing_the_report(run_dir, tmp_path, capsys, flag, name, allowed):
    assert main(["report", str(run_dir), flag, str(tmp_path / name)]) == 1
    out = _one_line(capsys, "report")
    assert f"argument {flag}: must end in {allowed}, got '{tmp_path / name}'" in out.err
    assert out.out == ""  # no report printed before the error
    assert not (tmp_path / name).exists()


def test_report_accepts_the_allowed_extensions_in_any_case(run_dir, tmp_path, capsys):
    assert main(["report", str(run_dir), "--plot", str(tmp_path / "c.SVG"), "--json", str(tmp_path / "r.json")]) == 0
    assert "| x |" in capsys.readouterr().out and (tmp_path / "c.SVG").exists()


@pytest.mark.parametrize("argv, flag, allowed", [
    (["plan", "--scene", "{s}", "--record", "{t}/r.txt"], "--record", ".json"),
    (["plan", "--scene", "{s}", "--html", "{t}/p.json"], "--html", ".html"),
    (["view", "--scene", "{s}", "--html", "{t}/v.png"], "--html", ".html"),
    (["scene", "--task", "dragging", "--out", "{t}/a.json", "--mjcf", "{t}/a.mjcf"], "--mjcf", ".xml"),
    (["evaluate", "classifier", "{t}", "--data", "{t}", "--json", "{t}/e.txt"], "--json", ".json"),
])
def test_other_commands_refuse_a_wrong_extension(scene_file, tmp_path, capsys, argv, flag, allowed):
    assert main([a.format(s=scene_file, t=tmp_path) for a in argv]) == 1
    out = _one_line(capsys, argv[0])
    assert f"argument {flag}: must end in {allowed}" in out.err
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # nothing written, not even the scene of `scene`


@pytest.mark.parametrize("argv, flag", [
    (["view", "--scene", "{s}", "--html", "{t}/new/v.html"], "--html"),
    (["plan", "--scene", "{s}", "--record", "{t}/new/r.json", "--budget", "600"], "--record"),
    (["scene", "--task", "dragging", "--out", "{t}/new/a.json"], "--out"),
    (["scene", "--task", "dragging", "--out", "{t}/a.json", "--mjcf", "{t}/new/deeper/a.xml"], "--mjcf"),
    (["report", "{t}", "--json", "{t}/new/r.json"], "--json"),
    (["demo", "--out", "{t}/new/demo", "--budget", "600"], "--out"),
])
def test_a_missing_output_folder_is_an_error_without_mkdir(scene_file, tmp_path, capsys, argv, flag):
    argv = [a.format(s=scene_file, t=tmp_path) for a in argv]
    out_arg = argv[argv.index(flag) + 1]
    assert main(argv) == 1
    out = _one_line(capsys, argv[0])
    missing = out_arg.rsplit("/", 1)[0]
    assert out.err.strip().endswith(f"error: {flag} {out_arg}: folder {missing} does not exist; create it, or give "
                                    "--mkdir to have it created")
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no folder made, no file written


def test_mkdir_creates_the_missing_folders(scene_file, tmp_path, capsys):
    page, xml = tmp_path / "a" / "b" / "v.html", tmp_path / "m" / "s.xml"
    assert main(["view", "--scene", str(scene_file), "--html", str(page), "--mkdir"]) == 0
    assert page.read_text().startswith("<!DOCTYPE html>") or page.stat().st_size > 1000
    assert main(["scene", "--task", "dragging", "--out", str(tmp_path / "n" / "s.json"), "--mjcf", str(xml),
                 "--mkdir"]) == 0
    assert (tmp_path / "n" / "s.json").exists() and xml.read_text().lstrip().startswith("<mujoco")


def test_run_folders_of_benchmark_collect_train_are_still_created(tmp_path, capsys):
    """The rule is about the folder of a named output: `--out` run folders are made by their command."""
    assert main(["suite", "--task", "dragging", "--scenes", "1", "--out", str(tmp_path / "a" / "b")]) == 0
    assert (tmp_path / "a" / "b" / "suite.json").exists()


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    from rope_planning.data import CollectConfig, collect_dataset

    root = tmp_path_factory.mktemp("free_data")
    task = make_task("dragging")
    for kind in ("free", "cluttered"):
        collect_dataset(task, CollectConfig(kind, 2, 2, seed=0, chunk_size=2), root / kind, progress=False)
    return root


@pytest.mark.parametrize("model, extra, what", [
    ("classifier", [], "a classifier"),
    ("recovery", ["--classifier", "no_such_classifier"], "a recovery network"),
])
def test_train_refuses_free_data_before_training(datasets, tmp_path, capsys, model, extra, what):
    """The refusal comes before the dynamics is even loaded (here: a dynamics run that does not exist)."""
    argv = ["train", model, "--data", str(datasets / "free"), "--dynamics", str(tmp_path / "no_such_dynamics"),
            *extra, "--out", str(tmp_path / "run"), "--quiet"]
    assert main(argv) == 1
    err = _one_line(capsys, "train").err.strip()
    assert err == (f"rope-planning train: error: --data {datasets / 'free'} holds no obstacles (collected with "
                   f"--scenes free): {what} trained on it learns nothing about obstacles; give data collected with "
                   "--scenes cluttered, or --allow-free if you mean it")
    assert not (tmp_path / "run").exists()
    # --allow-free, or cluttered data, passes this check: the next error is the missing dynamics run
    for data, allow in ((datasets / "free", ["--allow-free"]), (datasets / "cluttered", [])):
        argv[3] = str(data)
        assert main([*argv, *allow]) == 1
        err = capsys.readouterr().err
        assert "no obstacles" not in err and "no_such_dynamics" in err, err
