"""One rule for `--out` of benchmark, collect and train (issue 20, item 2): a new or empty folder, or
one holding a run of the same kind (resumed); anything else refused in one line before anything is
written, and the filesystem root, the home folder and the checkout refused even with --overwrite."""

import os
import shutil
from pathlib import Path

import pytest

from rope_planning.parallel import RAY_DIR
from rope_planning.cli.main import main
from rope_planning.data import CollectConfig, collect_dataset
from rope_planning.run_folders import checkout_root
from rope_planning.tasks import make_task

QUICK = Path(__file__).resolve().parents[1] / "data" / "suites" / "dragging_quick"
TINY = ["hidden=[8]", "train.max_epochs=1", "train.batch_size=16", "ensemble_size=2"]
WHAT = {"benchmark": "benchmark run", "collect": "dataset", "train": "training run"}
WRITTEN = ("run.json", "trials.jsonl", "errors.jsonl", ".lock", ".running", "manifest.json", "chunk_00000.npz",
           "config.yaml", "metrics.jsonl", "model.safetensors")


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("out_folders") / "free"
    collect_dataset(make_task("dragging"), CollectConfig("free", 6, 3, seed=0, chunk_size=3), out, progress=False)
    return out


def _benchmark(out, *extra: str) -> list[str]:
    return ["benchmark", "--suite", str(QUICK), "--methods", "a,b", "--trial", "noop", "--budget", "1",
            "--out", str(out), "--quiet", *extra]


def _collect(out) -> list[str]:
    return ["collect", "--task", "dragging", "--scenes", "free", "--trajectories", "2", "--steps", "2",
            "--chunk-size", "2", "--out", str(out)]


def _train(out, data, *extra: str) -> list[str]:
    return ["train", "dynamics", "--data", str(data), "--out", str(out), "--quiet", *TINY, *extra]


def _commands(out, data) -> dict[str, list[str]]:
    """Each command with `out`; train with --overwrite, which must not open a refused folder either."""
    return {"benchmark": _benchmark(out), "collect": _collect(out), "train": _train(out, data, "--overwrite")}


def _err(capsys) -> list[str]:
    return [line for line in capsys.readouterr().err.splitlines() if line.strip()]


def _listing(folder: Path) -> dict[str, int]:
    return {p.name: p.stat().st_size for p in folder.iterdir()}


@pytest.mark.parametrize("command", ["benchmark", "collect", "train"])
def test_filesystem_root_is_refused_before_anything_is_written(command, tmp_path, capsys):
    before = {name for name in WRITTEN if os.path.lexists(os.path.join("/", name))}
    # --data does not exist: the folder is refused before the dataset would be read
    assert main(_commands("/", tmp_path / "no_data")[command]) == 1
    assert _err(capsys) == [f"rope-planning {command}: error: / is the filesystem root, never the folder of a "
                            f"{WHAT[command]}; choose another --out"]
    assert {name for name in WRITTEN if os.path.lexists(os.path.join("/", name))} == before


@pytest.mark.parametrize("command", ["benchmark", "collect", "train"])
def test_home_folder_and_a_folder_holding_it_are_refused(command, tmp_path, monkeypatch, capsys, dataset):
    home = tmp_path / "home"
    home.mkdir()
    (home / ".bashrc").write_text("keep me\n")
    monkeypatch.setattr(Path, "home", classmethod(lambda cls: home))
    for out, why in ((home, "is the home folder"), (tmp_path, f"is a folder holding the home folder ({home})")):
        shown_before = _listing(out)
        assert main(_commands(out, dataset)[command]) == 1
        (line,) = _err(capsys)
        assert line.startswith(f"rope-planning {command}: error: {out} {why}, never the folder of a "), line
        assert line.endswith("; choose another --out")
        assert _listing(out) == shown_before
    assert (home / ".bashrc").read_text() == "keep me\n"


@pytest.mark.parametrize("command", ["benchmark", "collect", "train"])
def test_checkout_root_is_refused(command, capsys):
    root = checkout_root()
    if root is None:
        pytest.skip("the package is installed, not run from a checkout")
    before = _listing(root)
    # --data does not exist, so even a regression could not train into the checkout
    assert main(_commands(root, root / "no_such_dataset")[command]) == 1
    (line,) = _err(capsys)
    assert f"{root} is the rope_planning checkout, never the folder of a " in line
    assert {k for k in _listing(root) if k in WRITTEN} == {k for k in before if k in WRITTEN}


def test_dot_in_a_folder_of_other_content_is_refused_naming_it(tmp_path, monkeypatch, capsys, dataset):
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("keep me")
    monkeypatch.chdir(busy)
    for command, argv, what, advice in (
            ("benchmark", _benchmark("."), "benchmark run", "choose another --out"),
            ("collect", _collect("."), "dataset", "choose another --out"),
            ("train", _train(".", dataset), "training run", "choose an empty --out or pass --overwrite")):
        assert main(argv) == 1
        assert _err(capsys) == [f"rope-planning {command}: error: . ({busy}) is not empty and holds no {what}; "
                                f"{advice}"]
        assert _listing(busy) == {"notes.txt": 7}


def test_a_folder_of_another_kind_is_refused(tmp_path, capsys, dataset):
    run = tmp_path / "run"
    assert main(_benchmark(run)) == 0
    capsys.readouterr()
    data_copy = tmp_path / "data"
    shutil.copytree(dataset, data_copy)
    cases = [
        ("benchmark", _benchmark(data_copy), f"{data_copy} holds a dataset, not a benchmark run"),
        ("collect", _collect(run), f"{run} holds a benchmark run, not a dataset"),
        ("train", _train(data_copy, dataset, "--overwrite"), f"{data_copy} holds a dataset, not a training run"),
        ("train", _train(run, dataset, "--overwrite"), f"{run} holds a benchmark run, not a training run"),
    ]
    for command, argv, message in cases:
        run_before, data_before = _listing(run), _listing(data_copy)
        assert main(argv) == 1
        assert _err(capsys) == [f"rope-planning {command}: error: {message}; choose another --out"]
        assert _listing(run) == run_before and _listing(data_copy) == data_before


def test_new_empty_and_same_kind_folders_are_accepted(tmp_path, capsys, dataset):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(_benchmark(empty)) == 0
    assert main(_benchmark(empty)) == 0  # resumed: nothing left to run
    assert f"{empty}: 10/10 trials finished (0 now, 10 before)" in capsys.readouterr().out
    killed = tmp_path / "killed"  # a first session killed right after taking its lock and starting Ray
    (killed / RAY_DIR / "session_x").mkdir(parents=True)
    (killed / ".lock").touch()
    assert main(_benchmark(killed)) == 0 and (killed / "run.json").is_file()

    assert main(_collect(tmp_path / "new_data")) == 0
    assert main(_collect(tmp_path / "new_data")) == 0  # resumed: complete already
    assert "wrote" in capsys.readouterr().out

    assert main(_train(tmp_path / "dyn", dataset)) == 0
    assert main(_train(tmp_path / "dyn", dataset)) == 0
    assert "already holds this dynamics run" in capsys.readouterr().out
