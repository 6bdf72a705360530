"""Command-line errors, signals and the disk: every user error is one line and exit code 1, a bug is
a traceback and exit code 2, SIGTERM stops any command within 5 s (workers too) without spoiling
what it wrote, and an unreachable Ray address fails at once.

Most cases run `main([...])` in-process; the SIGTERM cases need real subprocesses.
"""

import argparse
import errno
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rope_planning.benchmark.suites import make_suite
from rope_planning.cli import arg_types
from rope_planning.cli.main import build_parser, main
from rope_planning.data import CollectConfig, collect_dataset, validate_dataset
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task

REPO = Path(__file__).resolve().parent.parent
HANG_S = 30  # a command still running this long after SIGTERM is hung, not slow
FLOAT_TYPES = (arg_types.finite_float, arg_types.positive_float, arg_types.nonnegative_float, arg_types.probability)


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cli") / "scene.json"
    generate_scene(make_task("dragging"), "cluttered", 0).save(path)
    return path


def _one_line_error(capsys, command: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"rope-planning {command}: error: "), err
    return err


def _all_options():
    """(command words, action) for every option of every (sub)command."""
    def walk(parser, words):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    yield from walk(sub, [*words, name])
            elif action.option_strings:
                yield words, action
    yield from walk(build_parser(), [])


def test_no_numeric_flag_takes_plain_float():
    plain = [(" ".join(w), a.option_strings[0]) for w, a in _all_options() if a.type is float]
    assert plain == []  # float("nan") parses: every float flag must use a checking type from arg_types
    assert sum(a.type in FLOAT_TYPES for _, a in _all_options()) >= 8  # --budget, --fps, --attempt-time, ...


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "NaN"])
def test_every_float_flag_refuses_non_finite_values(value, capsys):
    for words, action in _all_options():
        if action.type in FLOAT_TYPES:
            assert main([*words, f"{action.option_strings[0]}={value}"]) == 1  # = form: "-inf" is no option
            err = _one_line_error(capsys, " ".join(words))
            assert f"argument {action.option_strings[0]}" in err and "finite" in err


@pytest.mark.parametrize("argv, expected", [
    (["plan", "--budget", "0"], "must be positive"),
    (["collect", "--repeat-prob", "1.5"], "must be in [0, 1]"),
    (["collect", "--trajectories", "0"], "at least 1"),
    (["scene", "--task", "nope"], "unknown task 'nope'"),
    (["plan", "--seed", "-3"], "zero or positive"),
])
def test_bad_flag_values_are_one_line(argv, expected, capsys):
    assert main(argv) == 1
    assert expected in _one_line_error(capsys, argv[0])


def test_a_folder_where_a_file_is_expected(scene_file, tmp_path, capsys):
    folder = tmp_path / "folder"
    folder.mkdir()
    for argv in (["view", "--scene", str(folder), "--html", str(tmp_path / "v.html")],
                 ["plan", "--task", "dragging", "--scene", str(folder)],
                 ["plan", "--task", "dragging", "--scene", str(scene_file), "--record", str(folder)],
                 ["plan", "--task", "dragging", "--scene", str(scene_file), "--html", str(folder)],
                 ["scene", "--task", "dragging", "--out", str(folder)],
                 ["view", "--scene", str(scene_file), "--html", str(folder)]):
        assert main(argv) == 1
        assert "folder" in _one_line_error(capsys, argv[0])
    assert list(folder.iterdir()) == []


def test_unwritable_record_path_is_refused_before_planning(scene_file, tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("keep me\n")
    started = time.monotonic()
    assert main(["plan", "--task", "dragging", "--scene", str(scene_file), "--record",
                 str(blocker / "sub" / "record.json"), "--budget", "600"]) == 1
    err = _one_line_error(capsys, "plan")
    assert "argument --record" in err and "not a folder" in err
    assert time.monotonic() - started < 60  # refused while parsing, not after a 600 s trial
    assert blocker.read_text() == "keep me\n"


def test_deeply_nested_and_huge_scene_files(tmp_path, capsys):
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    assert main(["view", "--scene", str(deep), "--html", str(tmp_path / "x.html")]) == 1
    assert "nested too deeply" in _one_line_error(capsys, "view")
    huge = tmp_path / "huge.json"
    with huge.open("wb") as f:
        f.truncate(arg_types.MAX_SCENE_BYTES + 1)  # sparse: no need to write megabytes
    assert main(["view", "--scene", str(huge), "--html", str(tmp_path / "x.html")]) == 1
    assert "MB" in _one_line_error(capsys, "view")
    assert not (tmp_path / "x.html").exists()


@pytest.mark.parametrize("override, expected", [("hidden=[1,", "not valid YAML"), ("nokey", "not key=value"),
                                               ("zzz=1", "unknown")])
def test_bad_config_override_is_one_line(override, expected, tmp_path, capsys):
    assert main(["train", "dynamics", "--data", str(tmp_path), "--out", str(tmp_path / "run"), override]) == 1
    assert expected in _one_line_error(capsys, "train")


def test_full_disk_is_one_line_and_keeps_what_was_there(monkeypatch, tmp_path, capsys):
    out = tmp_path / "scene.json"
    out.write_text("previous\n")

    def disk_full(self, path):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr("rope_planning.scenes.Scene.save", disk_full)
    assert main(["scene", "--task", "dragging", "--out", str(out)]) == 1
    assert "No space left on device" in _one_line_error(capsys, "scene")
    assert out.read_text() == "previous\n"


def test_out_of_memory_is_one_line(monkeypatch, tmp_path, capsys):
    def no_memory(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr("rope_planning.cli.scene_cmd.generate_scene", no_memory)
    assert main(["scene", "--task", "dragging", "--out", str(tmp_path / "s.json")]) == 1
    assert "out of memory" in _one_line_error(capsys, "scene")


def test_a_bug_is_not_disguised_as_a_user_error(monkeypatch, tmp_path, capsys):
    def bug(*args, **kwargs):
        return {}["missing"]  # a KeyError inside the package

    monkeypatch.setattr("rope_planning.cli.scene_cmd.generate_scene", bug)
    assert main(["scene", "--task", "dragging", "--out", str(tmp_path / "s.json")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and "KeyError: 'missing'" in err and "this is a bug" in err
    assert "rope-planning scene: error:" not in err


def test_unreachable_ray_address_fails_at_once(tmp_path, capsys):
    pytest.importorskip("ray", reason="Ray is an optional extra")
    suite = tmp_path / "suite"
    make_suite("dragging", suite, n_scenes=1)
    with socket.socket() as s:  # a port with nothing listening
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    argv = ["benchmark", "--task", "dragging", "--suite", str(suite), "--methods", "classifier", "--trial",
            "noop", "--backend", "ray", "--address", f"127.0.0.1:{port}", "--out", str(tmp_path / "run"), "--quiet"]
    assert main(argv) == 1
    err = _one_line_error(capsys, "benchmark")
    assert f"no Ray cluster at 127.0.0.1:{port}" in err


def test_a_silent_listener_is_not_taken_for_a_ray_cluster():
    from rope_planning.parallel import BackendError, check_ray_address

    with socket.socket() as server:  # accepts connections, never answers (not gRPC)
        server.bind(("127.0.0.1", 0))
        server.listen()
        with pytest.raises(BackendError, match="no answer within"):
            check_ray_address(f"127.0.0.1:{server.getsockname()[1]}", timeout_s=0.5)
    with pytest.raises(BackendError, match="expected HOST:PORT"):
        check_ray_address("no-port-here")


# ---- SIGTERM -----------------------------------------------------------------------------------------

def _cli(*argv: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "rope_planning.cli.main", *argv], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(condition, proc: subprocess.Popen, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if proc.poll() is not None:
            pytest.fail(f"exited with {proc.returncode} before the point to interrupt: {proc.stderr.read()[-2000:]}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("never reached the point to interrupt")
        time.sleep(0.1)


def _terminate(proc: subprocess.Popen) -> tuple[int, list[int], str]:
    """SIGTERM `proc` (not its group: the command must stop its workers itself); return its exit code,
    the pids of its children still alive 3 s later (multiprocessing's resource tracker takes a moment to
    clean up after the workers), and its stderr. Fails if it has not stopped within HANG_S: the 5 s
    target itself is measured by scripts/bench/bench_stop_latency.py (docs/reliability.md), since a latency
    bound in a test fails on a loaded machine."""
    psutil = pytest.importorskip("psutil")
    children = psutil.Process(proc.pid).children(recursive=True)
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=HANG_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        pytest.fail(f"did not stop within {HANG_S} s of SIGTERM")
    _, alive = psutil.wait_procs(children, timeout=10)
    for p in alive:
        p.kill()
    return proc.returncode, [p.pid for p in alive], proc.stderr.read()


def _jsonl(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def test_sigterm_stops_benchmark_workers_and_keeps_finished_trials(tmp_path):
    suite = tmp_path / "suite"
    make_suite("dragging", suite, n_scenes=6)
    argv = ["benchmark", "--task", "dragging", "--suite", str(suite), "--methods", "classifier,no-classifier",
            "--trial", "synthetic", "--budget", "0.5", "--workers", "2", "--out", str(tmp_path / "run"), "--quiet"]
    trials = tmp_path / "run" / "trials.jsonl"
    proc = _cli(*argv)
    _wait_for(lambda: len(_jsonl(trials)) >= 2, proc)
    code, alive, err = _terminate(proc)
    assert code == 143 and "terminated" in err and alive == []
    before = trials.read_text().splitlines()
    assert 2 <= len(before) < 12 and all(json.loads(line) for line in before)  # whole lines only
    assert main(argv) == 0  # resumes: finished trials kept as they were, the rest run
    after = trials.read_text().splitlines()
    assert after[: len(before)] == before and len(after) == 12


def test_sigterm_stops_collect_workers_and_leaves_a_valid_dataset(tmp_path):
    out = tmp_path / "ds"
    proc = _cli("collect", "--task", "dragging", "--scenes", "free", "--trajectories", "60", "--steps", "20",
                "--chunk-size", "1", "--workers", "2", "--out", str(out))
    _wait_for(lambda: len(list(out.glob("chunk_*.npz"))) >= 2, proc)
    code, alive, err = _terminate(proc)
    assert code == 143 and "terminated" in err and alive == []
    report = validate_dataset(out, require_complete=False)
    assert report.ok, report.errors
    assert 2 <= report.trajectories < 60


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("tiny") / "ds"
    collect_dataset(make_task("dragging"), CollectConfig(scenes="free", trajectories=4, steps=10, seed=1,
                                                          chunk_size=4), out, progress=False)
    return out


def test_sigterm_stops_training(tiny_dataset, tmp_path):
    run = tmp_path / "run"
    proc = _cli("train", "dynamics", "--data", str(tiny_dataset), "--out", str(run), "--quiet",
                "train.max_epochs=100000", "train.patience=100000")
    _wait_for(lambda: (run / "metrics.jsonl").exists() and (run / "metrics.jsonl").stat().st_size > 0, proc)
    code, alive, err = _terminate(proc)
    assert code == 143 and "terminated" in err and alive == []


def test_sigterm_stops_planning(scene_file, tmp_path):
    record = tmp_path / "record.json"
    # a goal in a far corner (the shipped models solve scene_file's own goal in one 0.3 s attempt) and
    # a wall-clock budget: 300 s of it outlasts the test (300 s of robot time is ~300 actions, a few s)
    far = tmp_path / "far.json"
    far.write_text(json.dumps({**json.loads(scene_file.read_text()), "goal": [0.75, -0.75, 0.015]}))
    proc = _cli("plan", "--task", "dragging", "--scene", str(far), "--method", "no-classifier",
                "--budget", "300", "--budget-clock", "wall", "--record", str(record))
    first: list[str] = []
    _wait_for(lambda: first.append(proc.stdout.readline()) or first[-1].startswith("  "), proc, timeout_s=180)
    code, alive, err = _terminate(proc)
    assert code == 143 and "terminated" in err and alive == []
    assert not record.exists()  # no half-written record


def test_sigterm_forces_an_exit_when_native_code_does_not_return():
    # libc's system() waits for its child through EINTR: Python's handler cannot run until it returns, so
    # only the watchdog thread (woken by the C-level handler, the GIL released by ctypes) can stop it.
    code = ("import ctypes\nfrom rope_planning.cli.termination import sigterm_stops\n"
            "with sigterm_stops('rope-planning test'):\n"
            "    print('ready', flush=True)\n    ctypes.CDLL(None).system(b'sleep 8')\n")
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    assert proc.stdout.readline() == "ready\n"
    time.sleep(0.3)  # inside system()
    code, _, err = _terminate(proc)
    assert code == 143 and "rope-planning test: terminated (forced after 3 s)" in err
