"""The Ray backend on a real local head (127.0.0.1): the same records as the local backend, for
the benchmark and for `rope-planning collect`. One head serves both tests (it takes ~5 s to start).

The head runs under `ray start --block` in its own session; SIGTERM to that process stops exactly
this cluster (`ray stop` would stop every Ray cluster of the machine's user). Token authentication
is on, with a fresh token shared by head and client through RAY_AUTH_TOKEN.
"""

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from rope_planning.benchmark.runner import run_benchmark
from rope_planning.benchmark.suites import load_suite, make_suite
from rope_planning.benchmark.trial_functions import synthetic_trial
from rope_planning.data import load_dataset
from rope_planning.cli.main import main

pytest.importorskip("ray", reason="Ray is an optional extra: pip install 'rope_planning[ray]'")

VOLATILE = ("wall_s", "worker", "finished")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def ray_head():
    port = _free_port()
    temp = tempfile.mkdtemp(prefix="rpray_", dir="/tmp")  # short: Ray's socket paths must fit 107 chars
    env = {**os.environ, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)}
    ray_cli = Path(sys.executable).with_name("ray")
    head = subprocess.Popen([str(ray_cli), "start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}",
                             "--num-cpus=1", "--include-dashboard=false", "--disable-usage-stats",
                             f"--temp-dir={temp}", "--block"], env=env, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    log = []
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        line = head.stdout.readline()
        log.append(line)
        if "Ray runtime started" in line or head.poll() is not None:
            break
    try:
        if head.poll() is not None or "Ray runtime started" not in log[-1]:
            pytest.fail("ray head did not start:\n" + "".join(log[-30:]))
        yield f"127.0.0.1:{port}", env
    finally:
        head.send_signal(signal.SIGTERM)
        try:
            head.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
            head.wait()
        shutil.rmtree(temp, ignore_errors=True)


def test_benchmark_on_a_local_ray_head(ray_head, tmp_path):
    address, env = ray_head
    suite_dir = tmp_path / "suite"
    make_suite("dragging", suite_dir, n_scenes=3)
    methods = "no-classifier,classifier"
    out = tmp_path / "ray_run"
    cmd = [sys.executable, "-m", "rope_planning.cli.main", "benchmark", "--task", "dragging", "--suite",
           str(suite_dir), "--methods", methods, "--trial", "synthetic", "--budget", "0.05", "--workers", "0",
           "--backend", "ray", "--address", address, "--out", str(out), "--quiet"]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "6/6 trials finished" in done.stdout
    ray_entries = [json.loads(x) for x in (out / "trials.jsonl").read_text().splitlines()]
    local = tmp_path / "local_run"
    run_benchmark(load_suite(suite_dir), methods.split(","), local, synthetic_trial, "synthetic", budget_s=0.05,
                  progress=False)
    local_entries = [json.loads(x) for x in (local / "trials.jsonl").read_text().splitlines()]

    def stable(entries):
        return {(e["scene"], e["method"]): {k: v for k, v in e.items() if k not in VOLATILE} for e in entries}

    assert stable(ray_entries) == stable(local_entries)
    assert all(e["worker"].split(":")[1] != str(os.getpid()) for e in ray_entries)


def test_collect_on_a_local_ray_head(ray_head, tmp_path):
    address, env = ray_head
    args = ["collect", "--task", "dragging", "--scenes", "cluttered", "--trajectories", "4", "--steps", "3",
            "--chunk-size", "2", "--seed", "11"]
    cmd = [sys.executable, "-m", "rope_planning.cli.main", *args, "--workers", "0", "--backend", "ray",
           "--address", address, "--out", str(tmp_path / "ray")]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr[-3000:]
    assert main([*args, "--workers", "1", "--out", str(tmp_path / "local")]) == 0
    on_ray, local = load_dataset(tmp_path / "ray"), load_dataset(tmp_path / "local")
    assert on_ray.dataset_id == local.dataset_id
    np.testing.assert_array_equal(on_ray.states, local.states)
