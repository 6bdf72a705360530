"""Outputs never destroy inputs or old files: an output path equal to one of the command's inputs (or
to a record file inside an input folder) is refused before any work, and a write that fails (a full
disk, here a file-size limit: EFBIG, as ENOSPC would) leaves the old file whole and no temporary file.
"""

from __future__ import annotations

import json
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from rope_planning.benchmark.runner import run_benchmark
from rope_planning.benchmark.suites import load_suite, make_suite
from rope_planning.benchmark.trial_functions import noop_trial
from rope_planning.atomic_files import atomic_output, atomic_save, atomic_write_text, temporary_name
from rope_planning.cli.main import main
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task

CLASH = "writing it would destroy what the command reads: choose another output path"


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("outputs") / "s.json"
    generate_scene(make_task("dragging"), "cluttered", 0).save(path)
    generate_scene(make_task("dragging"), "cluttered", 0).save(path.with_suffix(".html"))  # an --html that clashes
    return path


@pytest.mark.parametrize("argv, flags", [
    (["view", "--scene", "{h}", "--html", "{h}"], ("--html", "--scene")),
    (["view", "--scene", "{h}", "--html", "{d}/../{d.name}/{h.name}"], ("--html", "--scene")),
    (["plan", "--scene", "{s}", "--record", "{s}"], ("--record", "--scene")),
    (["plan", "--scene", "{h}", "--html", "{h}"], ("--html", "--scene")),
    (["benchmark", "--task", "dragging", "--suite", "{d}", "--methods", "no-classifier", "--out", "{d}"],
     ("--out", "--suite")),
    (["train", "dynamics", "--data", "{d}", "--out", "{d}"], ("--out", "--data")),
])
def test_an_output_equal_to_an_input_is_refused_before_any_work(argv, flags, scene_file, capsys):
    before = scene_file.read_bytes()
    names = {"s": scene_file, "h": scene_file.with_suffix(".html"), "d": scene_file.parent}
    code = main([a.format(**names) for a in argv])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and CLASH in err
    assert f"{flags[0]} " in err and f"({flags[1]})" in err
    assert scene_file.read_bytes() == before


def test_two_outputs_on_one_path_are_refused(scene_file, tmp_path, capsys):
    out = tmp_path / "x.xml"
    assert main(["scene", "--task", "dragging", "--out", str(out), "--mjcf", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"--mjcf {out} is also written as --out; one would replace the other" in err and not out.exists()
    out = out.with_suffix(".csv")
    assert main(["report", str(tmp_path), "--csv", str(out), "--scene-csv", str(out)]) == 1


def test_a_record_file_of_an_input_folder_is_refused_a_new_file_there_is_not(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "trials.jsonl").write_text("")
    (run / "run.json").write_text("{}")
    assert main(["report", str(run), "--json", str(run / "run.json")]) == 1
    err = capsys.readouterr().err
    assert f"--json {run / 'run.json'} is a record file of RUNS {run}" in err and CLASH in err
    assert (run / "run.json").read_text() == "{}"
    main(["report", str(run), "--json", str(run / "summary.json")])
    assert CLASH not in capsys.readouterr().err


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "page.html"
    target.write_text("old page")

    def broken(tmp: Path) -> None:
        tmp.write_text("half a pa")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        atomic_save(target, broken)
    with pytest.raises(RuntimeError), atomic_output(target) as f:
        f.write("half")
        raise RuntimeError("killed")
    assert target.read_text() == "old page" and sorted(p.name for p in tmp_path.iterdir()) == ["page.html"]
    atomic_write_text(target, "new page")
    assert target.read_text() == "new page" and not temporary_name(target).exists()
    assert temporary_name(tmp_path / "plot.svg").suffix == ".svg"  # matplotlib reads the format from it


def _limited(limit: int):
    def preexec() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return preexec


def test_a_full_disk_keeps_every_old_output_whole(scene_file, tmp_path):
    """The commands write pages, scenes, MJCF and JSON figures through a file-size limit smaller than
    what they write: each fails in one line (exit 1), and the old files are byte-identical."""
    make_suite("dragging", tmp_path / "suite", n_scenes=1)
    run_benchmark(load_suite(tmp_path / "suite"), ["no-classifier"], tmp_path / "run", noop_trial, "noop",
                  budget_s=5, progress=False)
    olds = {name: f"old {name}\n" * 3 for name in ("page.html", "scene.json", "model.xml", "report.html",
                                                     "trials.csv", "report.json")}
    for name, text in olds.items():
        (tmp_path / name).write_text(text)
    runs = [(["view", "--scene", str(scene_file), "--html", str(tmp_path / "page.html")], 200),
            (["scene", "--task", "dragging", "--seed", "3", "--out", str(tmp_path / "scene.json")], 200),
            # the scene (~4 kB) fits, its MJCF (~9 kB) does not
            (["scene", "--task", "dragging", "--seed", "3", "--out", str(tmp_path / "new.json"),
              "--mjcf", str(tmp_path / "model.xml")], 6000),
            (["report", str(tmp_path / "run"), "--html", str(tmp_path / "report.html")], 200),
            (["report", str(tmp_path / "run"), "--csv", str(tmp_path / "trials.csv")], 200),
            (["report", str(tmp_path / "run"), "--json", str(tmp_path / "report.json")], 200)]
    for argv, limit in runs:
        done = subprocess.run([sys.executable, "-m", "rope_planning", *argv], capture_output=True, text=True,
                              preexec_fn=_limited(limit), timeout=300)
        lines = [line for line in done.stderr.strip().splitlines() if "replaying trial" not in line]
        assert done.returncode == 1, done.stderr
        assert len(lines) == 1 and "error: File too large: " in lines[0], done.stderr
    for name, text in olds.items():
        assert (tmp_path / name).read_text() == text
    assert not [p.name for p in tmp_path.rglob("*") if ".tmp" in p.name]
    assert json.loads((tmp_path / "new.json").read_text())["seed"] == 3  # written whole before the MJCF failed
