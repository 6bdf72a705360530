"""Two runs never share a folder, and a run folder that does hold lines of another run says so
(issue 20, item 8): `collect` takes the lock `benchmark` takes, and trials of another task or suite
in trials.jsonl are counted out loud, by `benchmark` on resume and by `report`."""

import json
import subprocess
import sys
import time
from pathlib import Path

from rope_planning.cli.main import main
from rope_planning.run_folders import locked

SUITES = Path(__file__).resolve().parents[1] / "data" / "suites"


def _benchmark(out, suite="dragging_quick", *extra: str) -> list[str]:
    return ["benchmark", "--suite", str(SUITES / suite), "--methods", "a,b", "--trial", "noop", "--budget", "1",
            "--out", str(out), "--quiet", *extra]


def _collect(out, trajectories: int = 2) -> list[str]:
    return ["collect", "--task", "dragging", "--scenes", "free", "--trajectories", str(trajectories), "--steps", "2",
            "--chunk-size", "2", "--out", str(out)]


def _err(capsys) -> list[str]:
    return [line for line in capsys.readouterr().err.splitlines() if line.strip()]


def test_collect_is_refused_while_another_collect_holds_the_folder(tmp_path, capsys):
    out = tmp_path / "d"
    out.mkdir()
    with locked(out, "collect run"):
        assert main(_collect(out)) == 1
    assert _err(capsys) == [f"rope-planning collect: error: {out} is in use by another collect run"]
    assert sorted(p.name for p in out.iterdir()) == [".lock"]  # no manifest, no chunk
    assert main(_collect(out)) == 0  # the lock is gone with its holder


def test_two_identical_collect_processes_do_not_both_do_the_work(tmp_path, capsys):
    out = tmp_path / "d"
    cmd = [sys.executable, "-m", "rope_planning.cli.main", *_collect(out, trajectories=200)]
    first = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 60
        while time.time() < deadline and not (out / "manifest.json").exists():
            time.sleep(0.05)
        assert (out / "manifest.json").exists() and first.poll() is None
        assert main(_collect(out, trajectories=200)) == 1
        assert _err(capsys) == [f"rope-planning collect: error: {out} is in use by another collect run"]
    finally:
        first.kill()
        first.wait()


def test_benchmark_is_refused_while_another_benchmark_holds_the_folder(tmp_path, capsys):
    out = tmp_path / "r"
    out.mkdir()
    with locked(out, "benchmark run"):
        assert main(_benchmark(out)) == 1
    assert _err(capsys) == [f"rope-planning benchmark: error: {out} is in use by another benchmark run"]
    assert sorted(p.name for p in out.iterdir()) == [".lock"]


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_trials_of_another_task_are_counted_out_loud_and_not_taken_as_done(tmp_path, capsys, caplog):
    run, dual = tmp_path / "run", tmp_path / "dual"
    assert main(_benchmark(run, "dragging_quick", "--max-scenes", "2")) == 0
    assert main(_benchmark(dual, "dual_quick")) == 0
    with open(run / "trials.jsonl", "a") as f:  # an edited shared folder: the dual run's 10 lines appended
        f.write((dual / "trials.jsonl").read_text())
    capsys.readouterr()
    with caplog.at_level("WARNING"):
        assert main(_benchmark(run, "dragging_quick")) == 0
    warning = f"{run / 'trials.jsonl'}: ignored 10 trials of another task or suite (10 of task 'dual')"
    assert warning in caplog.messages
    # dual's scene_002..004 lines share the (scene, method) keys, yet those dragging trials still ran
    assert f"{run}: 10/10 trials finished (6 now, 4 before)" in capsys.readouterr().out
    caplog.clear()
    with caplog.at_level("WARNING"):
        assert main(["report", str(run)]) == 0
    assert warning in caplog.messages
    out = capsys.readouterr().out
    assert "| a | 5 |" in out and "| b | 5 |" in out and "duplicate" not in out


def test_trials_of_another_seed_or_unknown_scene_are_counted(tmp_path, capsys, caplog):
    run, other = tmp_path / "run", tmp_path / "other"
    assert main(_benchmark(run)) == 0
    assert main(_benchmark(other, "dragging_quick", "--seed", "7")) == 0
    stray = _lines(other / "trials.jsonl")[:3]
    stray[2] = {**stray[2], "scene": "scene_999", "seed": _lines(run / "trials.jsonl")[0]["seed"]}
    with open(run / "trials.jsonl", "a") as f:
        f.writelines(json.dumps(e) + "\n" for e in stray)
    with caplog.at_level("WARNING"):
        assert main(_benchmark(run)) == 0
    assert (f"{run / 'trials.jsonl'}: ignored 3 trials of another task or suite (2 with another scene seed, "
            "1 of scenes not in the suite)") in caplog.messages
    caplog.clear()
    with caplog.at_level("WARNING"):  # report knows no suite: a scene of the run's seeds passes, the other two do not
        assert main(["report", str(run)]) == 0
    assert (f"{run / 'trials.jsonl'}: ignored 2 trials of another task or suite (2 with another scene seed)"
            in caplog.messages)


def test_a_clean_run_says_nothing(tmp_path, capsys, caplog):
    run = tmp_path / "run"
    with caplog.at_level("WARNING"):
        assert main(_benchmark(run)) == 0
        assert main(_benchmark(run)) == 0
        assert main(["report", str(run)]) == 0
    assert "ignored" not in caplog.text
