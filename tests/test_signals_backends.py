"""SIGTERM exits 143 ("terminated") and SIGINT 130 ("interrupted") with every backend, for `benchmark` and
`collect`: in this process (--workers 1), a local process pool, and a private Ray cluster. Ray's `ray.get`
and `ray.wait` re-raise any KeyboardInterrupt (the CLI's `Terminated` too) as a plain one; the CLI turns it
back into `Terminated` when a SIGTERM arrived. A private Ray cluster writes nothing into the home folder or
/tmp/ray: its session files live in RUN/.ray, or in a /tmp/rp-ray-UID-PID-* folder removed at the end.

Each Ray case starts a private cluster (~5-10 s), as tests/test_benchmark_ray.py does.
"""

import json
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from rope_planning.benchmark.suites import make_suite
from rope_planning.cli.termination import Terminated, sigterm_stops
from rope_planning.parallel import MAX_RAY_DIR_BYTES, RAY_DIR, private_ray_dir, ray_temp_fallback

psutil = pytest.importorskip("psutil", reason="psutil lists the children left: pip install 'rope_planning[dev]'")

REPO = Path(__file__).resolve().parent.parent
HANG_S = 30  # still running this long after the signal: hung, not slow
EXPECTED = {signal.SIGTERM: (143, "terminated"), signal.SIGINT: (130, "interrupted")}


def test_a_keyboard_interrupt_raised_again_after_sigterm_is_a_termination():
    """What Ray's signal check does: catch the handler's Terminated and raise a plain KeyboardInterrupt."""
    with pytest.raises(Terminated):
        with sigterm_stops("rope-planning test"):
            try:
                signal.raise_signal(signal.SIGTERM)
            except KeyboardInterrupt:
                raise KeyboardInterrupt from None
    with pytest.raises(KeyboardInterrupt) as caught:  # a Ctrl-C afterwards is a Ctrl-C again
        with sigterm_stops("rope-planning test"):
            raise KeyboardInterrupt
    assert type(caught.value) is KeyboardInterrupt


def test_private_ray_dir_is_in_the_run_folder_only_where_the_socket_paths_fit(tmp_path):
    short = Path(tempfile.mkdtemp(prefix="rp", dir="/tmp"))
    try:
        folder, temporary = private_ray_dir(short / "run")
        assert (folder, temporary) == (short / "run" / RAY_DIR, False)
        assert folder.stat().st_mode & 0o777 == 0o700
    finally:
        subprocess.run(["rm", "-rf", str(short)], check=True)
    long_run = tmp_path / ("x" * MAX_RAY_DIR_BYTES)
    fallback = ray_temp_fallback(long_run)
    assert len(os.fsencode(fallback)) <= MAX_RAY_DIR_BYTES and fallback.name.startswith(f"rp-ray-{os.getuid()}-")
    try:
        fallback.mkdir(mode=0o777)
        (fallback / "left-by-a-forced-stop").write_text("x")
        assert private_ray_dir(long_run) == (fallback, True)
        assert list(fallback.iterdir()) == [] and fallback.stat().st_mode & 0o777 == 0o700
        assert not long_run.exists()
        fallback.rmdir()
        fallback.write_text("a file under that name")  # taken (in /tmp: maybe by another user): a new folder
        folder, temporary = private_ray_dir(long_run)
        assert temporary and folder.name.startswith(f"rp-ray-{os.getuid()}-{os.getpid()}-")
        assert len(os.fsencode(folder)) <= MAX_RAY_DIR_BYTES and folder.stat().st_mode & 0o777 == 0o700
        folder.rmdir()
    finally:
        subprocess.run(["rm", "-rf", str(fallback)], check=True)


def _running(p) -> bool:
    try:
        return p.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _stopped_line(err: str, kind: str, sig: int) -> bool:
    """The command's last word: "terminated" (or, where cleaning up took over GRACE_S, "terminated (forced
    after 3 s)", same exit code) / "interrupted"."""
    word = EXPECTED[sig][1]
    return f"rope-planning {kind}: {word}\n" in err or (
        sig == signal.SIGTERM and f"rope-planning {kind}: terminated (forced after 3 s)\n" in err)


def _command(kind: str, backend: str, workers: int, out: Path, tmp_path: Path) -> tuple[list[str], callable]:
    """(argv, ready()): a run that goes on for minutes, and when it is well under way."""
    if kind == "benchmark":
        suite = tmp_path / "suite"
        make_suite("dragging", suite, n_scenes=8)
        argv = ["benchmark", "--task", "dragging", "--suite", str(suite), "--methods", "classifier,no-classifier",
                "--trial", "synthetic", "--budget", "0.3", "--out", str(out), "--quiet"]
        trials = out / "trials.jsonl"
        ready = lambda: trials.exists() and trials.read_text().count("\n") >= 2  # noqa: E731
    else:
        argv = ["collect", "--task", "dragging", "--scenes", "free", "--trajectories", "200", "--steps", "20",
                "--chunk-size", "1", "--out", str(out)]
        ready = lambda: len(list(out.glob("chunk_*.npz"))) >= 2  # noqa: E731
    return [*argv, "--workers", str(workers), "--backend", backend], ready


def _sigint_as_in_a_terminal() -> None:
    """SIGINT at its default in the command, as a terminal's Ctrl-C finds it: a test run started in the
    background by a non-interactive shell inherits SIGINT ignored (POSIX), and so would the command."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _signal_run(argv: list[str], ready, sig: int, env: dict[str, str]) -> tuple[int, str, int, list[int]]:
    """Run the CLI until `ready()`, send `sig` to it (not its group); -> (exit code, stderr, pid, the pids
    of its children still running 10 s after it ended)."""
    import time

    proc = subprocess.Popen([sys.executable, "-m", "rope_planning.cli.main", *argv], cwd=REPO, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_sigint_as_in_a_terminal)
    deadline = time.monotonic() + 180
    while not ready():
        if proc.poll() is not None:
            pytest.fail(f"exited with {proc.returncode} before the signal: {proc.stderr.read()[-2000:]}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("never got under way")
        time.sleep(0.1)
    children = psutil.Process(proc.pid).children(recursive=True)
    proc.send_signal(sig)
    try:
        proc.wait(timeout=HANG_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        pytest.fail(f"did not stop within {HANG_S} s of the signal")
    _, alive = psutil.wait_procs(children, timeout=10)
    for p in alive:
        p.kill()
    # a zombie has exited (its parent, a Ray server that exited too, left it to be reaped)
    return proc.returncode, proc.stderr.read(), proc.pid, [p.pid for p in alive if _running(p)]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
@pytest.mark.parametrize("kind", ["benchmark", "collect"])
@pytest.mark.parametrize("workers", [1, 2], ids=["in-process", "process-pool"])
def test_local_backend_exit_codes(kind, workers, sig, tmp_path):
    argv, ready = _command(kind, "local", workers, tmp_path / "out", tmp_path)
    code, err, _, alive = _signal_run(argv, ready, sig, dict(os.environ))
    assert code == EXPECTED[sig][0], err[-2000:]
    assert _stopped_line(err, kind, sig), err[-2000:]
    assert alive == []


def _ray_env(home: Path) -> dict[str, str]:
    home.mkdir()
    return {k: v for k, v in os.environ.items() if not k.startswith("RAY_")} | {"HOME": str(home)}


def _no_ray_files_outside(home: Path, pid: int, out: Path) -> None:
    assert list(home.rglob("*")) == []  # no ~/.ray/auth_token, nothing else
    assert not list(Path("/tmp/ray").glob(f"session_*_{pid}"))
    assert not list(Path(tempfile.gettempdir()).glob(f"rp-ray-{os.getuid()}-{pid}-*"))


def _short_folder() -> Path:
    """A run folder whose .ray fits Ray's socket paths (pytest's tmp_path is too long for them)."""
    return Path(tempfile.mkdtemp(prefix="rp", dir="/tmp"))


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
@pytest.mark.parametrize("kind", ["benchmark", "collect"])
def test_ray_backend_exit_codes_and_files(kind, sig, tmp_path):
    pytest.importorskip("ray", reason="Ray is an optional extra: pip install 'rope_planning[ray]'")
    # SIGTERM: a run folder short enough for RUN/.ray; SIGINT: pytest's long one, so the /tmp fallback, which
    # goes when the cluster stops (a SIGTERM stop forced after GRACE_S may leave it, until the next run there)
    short = _short_folder() if sig == signal.SIGTERM else None
    out = (short or tmp_path) / "out"
    home = tmp_path / "home"
    try:
        argv, ready = _command(kind, "ray", 2, out, tmp_path)
        code, err, pid, alive = _signal_run(argv, ready, sig, _ray_env(home))
        assert code == EXPECTED[sig][0], err[-2000:]
        assert _stopped_line(err, kind, sig), err[-2000:]
        assert alive == []
        assert "SIGTERM received" not in err  # Ray's crash handler prints no stack trace in this process
        _no_ray_files_outside(home, pid, out)
        if short is not None:
            assert [p.name for p in (out / RAY_DIR).glob(f"session_*_{pid}")], list((out / RAY_DIR).iterdir())
        else:
            assert not (out / RAY_DIR).exists() and not ray_temp_fallback(out).exists()
    finally:
        if short is not None:
            subprocess.run(["rm", "-rf", str(short)], check=True)


def test_a_completed_ray_run_keeps_its_files_in_the_run_folder(tmp_path):
    pytest.importorskip("ray", reason="Ray is an optional extra: pip install 'rope_planning[ray]'")
    short = _short_folder()
    suite, out, home = tmp_path / "suite", short / "run", tmp_path / "home"
    make_suite("dragging", suite, n_scenes=2)
    try:
        proc = subprocess.Popen([sys.executable, "-m", "rope_planning.cli.main", "benchmark", "--task", "dragging",
                                 "--suite", str(suite), "--methods", "classifier", "--trial", "noop", "--backend",
                                 "ray", "--workers", "2", "--out", str(out), "--quiet"], cwd=REPO, env=_ray_env(home),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _, err = proc.communicate(timeout=180)
        assert proc.returncode == 0, err[-2000:]
        assert len((out / "trials.jsonl").read_text().splitlines()) == 2
        assert json.loads((out / "run.json").read_text())["sessions"][-1]["backend"] == "ray"
        _no_ray_files_outside(home, proc.pid, out)
        ray_dir = out / RAY_DIR
        assert ray_dir.stat().st_mode & 0o777 == 0o700  # Ray makes it 0777; only this user may enter
        assert [p.name for p in ray_dir.glob(f"session_*_{proc.pid}")], list(ray_dir.iterdir())
        assert not (ray_dir / "auth_token").exists()  # the token goes with the cluster
    finally:
        subprocess.run(["rm", "-rf", str(short)], check=True)
