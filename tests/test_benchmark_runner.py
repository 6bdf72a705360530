"""Suites, runs, resume after a kill (nothing lost, nothing repeated), errors, determinism."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rope_planning.benchmark.runner import run_benchmark
from rope_planning.benchmark.suites import SuiteError, load_suite, make_suite
from rope_planning.benchmark.trial_functions import synthetic_trial
from rope_planning.cli.main import main
from rope_planning.errors import RopePlanningError
from rope_planning.parallel import BackendConfig

REPO = Path(__file__).resolve().parents[1]
METHODS = ["no-classifier", "classifier", "classifier+recovery"]
VOLATILE = ("wall_s", "worker", "finished")


@pytest.fixture(scope="module")
def suite_dir(tmp_path_factory):
    path = tmp_path_factory.mktemp("suite")
    make_suite("dragging", path, n_scenes=4)
    return path


def _lines(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "trials.jsonl").read_text().splitlines()]


def _stable(entries: list[dict]) -> dict:
    return {(e["scene"], e["method"]): {k: v for k, v in e.items() if k not in VOLATILE} for e in entries}


def test_suite_is_deterministic_and_checked(suite_dir, tmp_path):
    again = make_suite("dragging", tmp_path / "again", n_scenes=4)
    assert again.suite_id == load_suite(suite_dir).suite_id
    assert (tmp_path / "again" / "scene_003.json").read_bytes() == (suite_dir / "scene_003.json").read_bytes()
    scene = tmp_path / "again" / "scene_001.json"
    scene.write_text(scene.read_text().replace('"seed": 1000001', '"seed": 7'))
    with pytest.raises(SuiteError, match="checksum"):
        load_suite(tmp_path / "again")


def test_shipped_suites_are_intact():
    for task in ("dragging", "dual"):
        full, quick = load_suite(REPO / "data/suites" / task), load_suite(REPO / "data/suites" / f"{task}_quick")
        assert (full.task, len(full), quick.task, len(quick)) == (task, 100, task, 5)
        assert [p.read_bytes() for p in quick.scene_files] == [p.read_bytes() for p in full.scene_files[:5]]


def test_run_resume_adds_only_missing_trials(suite_dir, tmp_path):
    suite, out = load_suite(suite_dir), tmp_path / "run"
    s1 = run_benchmark(suite, METHODS[:2], out, synthetic_trial, "synthetic", budget_s=0, max_scenes=3,
                       progress=False)
    assert (s1.total, s1.finished, s1.already_done) == (6, 6, 0)
    s2 = run_benchmark(suite, METHODS[:2], out, synthetic_trial, "synthetic", budget_s=0, max_scenes=3,
                       progress=False)
    assert (s2.finished, s2.already_done) == (0, 6)
    s3 = run_benchmark(suite, METHODS, out, synthetic_trial, "synthetic", budget_s=0, progress=False)
    assert (s3.total, s3.finished, s3.already_done) == (12, 6, 6)
    keys = [(e["scene"], e["method"]) for e in _lines(out)]
    assert len(keys) == len(set(keys)) == 12
    seeds = {e["scene"]: set() for e in _lines(out)}
    for e in _lines(out):
        seeds[e["scene"]].add(e["seed"])
    assert all(len(s) == 1 for s in seeds.values())  # methods share a scene's seed: paired comparison
    with pytest.raises(RopePlanningError, match="budget_s"):
        run_benchmark(suite, METHODS, out, synthetic_trial, "synthetic", budget_s=5, progress=False)


def test_failing_trials_are_recorded_and_retried(suite_dir, tmp_path):
    suite, out = load_suite(suite_dir), tmp_path / "run"

    def flaky(task, scene_path, method, budget_s, seed):
        if "scene_001" in scene_path:
            raise RuntimeError("planner crashed")
        return synthetic_trial(task, scene_path, method, budget_s, seed)

    s1 = run_benchmark(suite, METHODS[:1], out, flaky, "synthetic", budget_s=0, progress=False)
    assert (s1.finished, s1.errors) == (3, 1)
    (error,) = [json.loads(x) for x in (out / "errors.jsonl").read_text().splitlines()]
    assert error["scene"] == "scene_001" and "planner crashed" in error["error"]
    s2 = run_benchmark(suite, METHODS[:1], out, synthetic_trial, "synthetic", budget_s=0, progress=False)
    assert (s2.finished, s2.errors, s2.already_done) == (1, 0, 3)


def test_results_do_not_depend_on_worker_count(suite_dir, tmp_path):
    suite = load_suite(suite_dir)
    run_benchmark(suite, METHODS, tmp_path / "w1", synthetic_trial, "synthetic", budget_s=0, progress=False)
    run_benchmark(suite, METHODS, tmp_path / "w2", synthetic_trial, "synthetic", budget_s=0,
                  backend=BackendConfig(workers=2), progress=False)
    assert _stable(_lines(tmp_path / "w1")) == _stable(_lines(tmp_path / "w2"))


def test_resume_after_sigkill_loses_and_repeats_nothing(suite_dir, tmp_path):
    out = tmp_path / "run"
    argv = ["benchmark", "--task", "dragging", "--suite", str(suite_dir), "--methods", ",".join(METHODS),
            "--trial", "synthetic", "--budget", "0.4", "--workers", "2", "--out", str(out), "--quiet"]
    proc = subprocess.Popen([sys.executable, "-m", "rope_planning.cli.main", *argv], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    trials = out / "trials.jsonl"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if trials.exists() and trials.read_text().count("\n") >= 3:
            break
        time.sleep(0.05)
    assert proc.poll() is None, f"benchmark ended before the kill: {proc.stderr.read().decode()[-2000:]}"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = trials.read_text().splitlines()
    assert 3 <= len(before) < 12
    with open(trials, "a") as f:  # what a kill in the middle of a write leaves behind
        f.write('{"scene": "scene_003", "method": "classi')
    assert main(argv) == 0
    after = _lines(out)
    keys = [(e["scene"], e["method"]) for e in after]
    assert len(keys) == 12 and set(keys) == {(f"scene_{i:03d}", m) for i in range(4) for m in METHODS}
    assert trials.read_text().splitlines()[: len(before)] == before  # finished trials kept as they were
    sessions = json.loads((out / "run.json").read_text())["sessions"]
    assert [s["to_run"] for s in sessions] == [12, 12 - len(before)]


def test_ctrl_c_stops_without_waiting_for_trials_in_flight(suite_dir, tmp_path):
    out = tmp_path / "run"
    argv = ["benchmark", "--task", "dragging", "--suite", str(suite_dir), "--methods", ",".join(METHODS),
            "--trial", "synthetic", "--budget", "30", "--workers", "2", "--out", str(out), "--quiet"]
    proc = subprocess.Popen([sys.executable, "-m", "rope_planning.cli.main", *argv], start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while not (out / "run.json").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # the workers are asleep in their 30 s trials
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 130 and "interrupted" in err
    assert time.monotonic() - t0 < 10  # did not wait for the trials in flight
    assert not (out / "trials.jsonl").exists() or (out / "trials.jsonl").read_text() == ""
    session = json.loads((out / "run.json").read_text())["sessions"][0]
    assert session["new_trials"] == 0 and "finished" in session  # the manifest still records the session
