"""Execution backends: run one function over many items in parallel, results as they finish.

`imap_unordered(fn, items, workers, backend)` is the one entry point (`BackendConfig` holds its
settings for callers that pass them on: `BackendConfig(...).imap(fn, items)`). Results come back in
completion order, so a caller that wants determinism must make each result depend only on its
item (the item carries its own seed), never on which worker ran it or when.

Backends:
- ``local``: a ``concurrent.futures.ProcessPoolExecutor`` with the ``spawn`` start method (safe with
  MuJoCo, torch and OMPL threads); ``workers=1`` runs in this process, with no pool at all.
- ``ray``: tasks on a Ray cluster. `address` ``HOST:PORT`` (or ``ray://HOST:PORT``): that cluster,
  refused within ~10 s when nothing there answers as a gRPC (Ray) server; ``"auto"``: a cluster
  already running on this machine; ``None``: ``RAY_ADDRESS`` if set, else a new private cluster on
  this machine, started with no dashboard and every Ray server bound to 127.0.0.1 (see
  `_start_local_ray`), and stopped at the end. That cluster's session files (sockets, logs) and its
  authentication token live in ``RUN/.ray`` (`run_dir`: the run's output folder), or, where that path
  is too long for Ray's Unix sockets, in ``/tmp/rp-ray-UID-HASH`` (of the run folder's path), removed
  at the end (`private_ray_dir`); never in ``~/.ray`` or ``/tmp/ray``. Ray is an optional extra:
  ``pip install rope_planning[ray]``. At most ``workers`` tasks are in flight at once
  (``workers=0``: as many as the cluster has CPUs).

`fn` must be a module-level function of an importable module (it is pickled by reference), and
for ``ray`` that module must be installed on the cluster's nodes.
"""

from __future__ import annotations

import contextlib
import hashlib
import multiprocessing
import os
import secrets
import shutil
import signal
import socket
import stat
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

from rope_planning.atomic_files import atomic_save
from rope_planning.errors import RopePlanningError

BACKENDS = ("local", "ray")

Item = TypeVar("Item")
Result = TypeVar("Result")


class BackendError(RopePlanningError):
    """A backend that cannot be used (unknown name, Ray not installed, cluster unreachable)."""


@dataclass(frozen=True)
class BackendConfig:
    """Where `imap_unordered` runs the work: `workers` processes (local) or tasks in flight (ray; 0: as
    many as the cluster has CPUs), the `backend` (BACKENDS), the Ray `address` (None: RAY_ADDRESS, else
    a private Ray on this machine), `fresh_process` (every item in a new worker process) and `run_dir` (the
    run's output folder: a private Ray cluster keeps its session files in ``run_dir/.ray``)."""

    workers: int = 1
    backend: str = "local"
    address: str | None = None
    fresh_process: bool = False
    run_dir: str | None = None

    def imap(self, fn: Callable[[Item], Result], items: Iterable[Item]) -> Iterator[tuple[Item, Result]]:
        """`imap_unordered(fn, items)` with these settings."""
        return imap_unordered(fn, items, self.workers, self.backend, self.address, self.fresh_process, self.run_dir)


def imap_unordered(
    fn: Callable[[Item], Result],
    items: Iterable[Item],
    workers: int = 1,
    backend: str = "local",
    address: str | None = None,
    fresh_process: bool = False,
    run_dir: str | Path | None = None,
) -> Iterator[tuple[Item, Result]]:
    """Yield ``(item, fn(item))`` for every item, in the order they finish.

    `fresh_process`: run every item in a new worker process (even with ``workers=1``), so no item
    sees state left by another (process-wide random generators, caches); costs a process start
    and the imports per item.

    An exception raised by `fn` propagates out of the iterator; callers that want to survive one
    bad item catch inside `fn`. An exception, closing the iterator early (break) or Ctrl-C stops
    the rest: queued work is cancelled and local workers busy with an item are terminated.
    `run_dir`: the run's output folder, where a private Ray cluster keeps its files (`private_ray_dir`).
    """
    if backend == "local":
        if workers < 1:
            raise BackendError(f"workers must be at least 1 for the local backend, got {workers}")
        return _local(fn, list(items), workers, fresh_process)
    if backend == "ray":
        if workers < 0:
            raise BackendError(f"workers must be 0 (all cluster CPUs) or more for the ray backend, got {workers}")
        return _ray(fn, list(items), workers, address, fresh_process, run_dir)
    raise BackendError(f"unknown backend {backend!r} (expected one of {', '.join(BACKENDS)})")


def _local(
    fn: Callable[[Item], Result], items: list[Item], workers: int, fresh_process: bool
) -> Iterator[tuple[Item, Result]]:
    if not items:
        return
    if not fresh_process and (workers == 1 or len(items) == 1):
        for item in items:
            yield item, fn(item)
        return
    pool = ProcessPoolExecutor(max_workers=min(workers, len(items)), mp_context=multiprocessing.get_context("spawn"),
                               max_tasks_per_child=1 if fresh_process else None,
                               initializer=_exit_with_parent, initargs=(os.getpid(),))
    finished = False
    try:
        pending: dict[Future, Any] = {pool.submit(fn, item): item for item in items}
        while pending:
            # A timeout keeps the main thread responsive to Ctrl-C while workers are busy.
            done, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            for future in done:
                item = pending.pop(future)
                try:
                    result = future.result()
                except BrokenProcessPool:
                    raise WorkerDied("a worker process died (killed, out of memory, or a crash in native "
                                     "code); work finished so far is kept", _dead_workers(pool)) from None
                yield item, result
        finished = True
    finally:
        if finished:
            pool.shutdown(wait=True)
        else:  # interrupted or failed: stop the trials in flight instead of waiting for them
            _terminate_workers(pool)


class WorkerDied(BackendError):
    """A local worker process died mid-item (segfault, os._exit, out-of-memory kill): the pool is broken.
    `exit_codes`: pid -> exit code (negative: signal) of each worker that died on its own, not
    stopped by the pool afterwards; the caller can map a pid to the item it ran."""

    def __init__(self, message: str, exit_codes: dict[int, int | None]):
        super().__init__(message)
        self.exit_codes = exit_codes


def _dead_workers(pool: ProcessPoolExecutor, timeout_s: float = 5.0) -> dict[int, int | None]:
    """The broken pool stops its other workers with SIGTERM; the ones that ended otherwise died."""
    processes = list((pool._processes or {}).values())  # no public API
    deadline = time.monotonic() + timeout_s
    for process in processes:
        process.join(timeout=max(0.0, deadline - time.monotonic()))
    return {p.pid: p.exitcode for p in processes if p.exitcode is not None and p.exitcode != -signal.SIGTERM}


def _terminate_workers(pool: ProcessPoolExecutor) -> None:
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
        return
    processes = list((pool._processes or {}).values())  # no public API before 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(timeout=5)


def _exit_with_parent(parent_pid: int) -> None:
    """Worker initializer: leave as soon as the parent is gone (killed with SIGKILL or SIGTERM), so a
    killed run never leaves orphans computing trials nobody will record."""

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise BackendError("the ray backend needs Ray: pip install 'rope_planning[ray]'") from None
    return ray


LOOPBACK = "127.0.0.1"
# Ray's switch for single-machine clusters (Windows, macOS): the node address is then 127.0.0.1. Without
# it Ray 2.x replaces a node IP of 127.0.0.1 by the machine's external address and its gRPC servers
# (GCS, raylet, workers) listen on every interface (tests/test_reliability_server.py checks this).
_RAY_LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
CONNECT_TIMEOUT_S = 5.0
_HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + b"\x00\x00\x00\x04\x00\x00\x00\x00\x00"  # + SETTINGS


def check_ray_address(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Raise BackendError unless something at ``HOST:PORT`` (or ``ray://HOST:PORT``) accepts a TCP
    connection and answers an HTTP/2 preface with a SETTINGS frame, as Ray's gRPC servers do, each
    within `timeout_s`. (Ray itself retries an address with nothing behind it for a minute or more.)
    With ``RAY_USE_TLS`` set only the TCP connection is checked."""
    hostport = address.split("://", 1)[-1]
    host, sep, port_text = hostport.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise BackendError(f"Ray address {address!r}: expected HOST:PORT (or 'auto')")
    try:
        with socket.create_connection((host, int(port_text)), timeout=timeout_s) as conn:
            if os.environ.get("RAY_USE_TLS", "0").lower() in ("1", "true"):
                return
            conn.sendall(_HTTP2_PREFACE)
            frame = conn.recv(9)
    except socket.timeout:
        raise BackendError(f"no Ray cluster at {hostport}: no answer within {timeout_s:g} s") from None
    except OSError as e:
        raise BackendError(f"no Ray cluster at {hostport}: {e.strerror or e}") from None
    if len(frame) < 9 or frame[3] != 0x04:  # HTTP/2 frame header: 3 bytes length, 1 byte type (4 = SETTINGS)
        raise BackendError(f"no Ray cluster at {hostport}: the server there does not speak gRPC")


RAY_DIR = ".ray"  # inside a run folder: the private Ray cluster's session files and token
# Ray's Unix sockets are TEMP/session_<date>_<time>_<us>_<pid>/sockets/plasma_store(.N), and a socket path holds
# at most 107 bytes on Linux: with Ray's part at most this long, what is left is the longest usable TEMP.
_RAY_SOCKET_TAIL = len("/session_2026-01-01_00-00-00_000000_4194304/sockets/plasma_store.99")
MAX_RAY_DIR_BYTES = 107 - _RAY_SOCKET_TAIL  # 40
_TOKEN_PATH_ENV = "RAY_AUTH_TOKEN_PATH"
_TOKEN_ENVS = ("RAY_AUTH_TOKEN", _TOKEN_PATH_ENV)  # a token the user gives Ray: used as it is


def _uid() -> int:
    return os.getuid() if hasattr(os, "getuid") else 0  # Windows has no user ids (nor Unix sockets)


def _short_temp_base() -> str:
    base = tempfile.gettempdir()
    return base if len(os.fsencode(base)) <= MAX_RAY_DIR_BYTES - len("/rp-ray-4294967295-0123456789ab") else "/tmp"


def ray_temp_fallback(run_dir: str | Path) -> Path:
    """The short folder a private Ray cluster of a run in `run_dir` uses when ``run_dir/.ray`` is too long:
    ``/tmp/rp-ray-UID-HASH`` (HASH: of the run folder's absolute path; the same folder on resume)."""
    digest = hashlib.sha256(os.fsencode(Path(run_dir).resolve())).hexdigest()[:12]
    return Path(_short_temp_base()) / f"rp-ray-{_uid()}-{digest}"


def _fresh_private_dir(path: Path) -> bool:
    """Make `path` a new, empty folder with mode 0700; a folder of this user already there (left by a run
    stopped by force) is removed first. False where the name is taken by anything else (a name in /tmp
    may have been made by anyone) or cannot be cleared."""
    try:
        if path.is_symlink() or path.exists():
            st = os.lstat(path)
            if not stat.S_ISDIR(st.st_mode) or st.st_uid != _uid():
                return False
            shutil.rmtree(path)
        path.mkdir(mode=0o700)
    except OSError:
        return False
    return True


def private_ray_dir(run_dir: str | Path | None) -> tuple[Path, bool]:
    """Where a private Ray cluster keeps its session files (sockets, logs) and token: ``run_dir/.ray``; or,
    when that absolute path is longer than `MAX_RAY_DIR_BYTES` (Ray's socket paths would not fit), the
    `ray_temp_fallback` (emptied first); or, without `run_dir` (or when that name is taken), a new
    ``rp-ray-UID-PID-XXXXXXXX`` in the system temp folder (``/tmp`` when that path is long too).
    -> (the folder, mode 0700; True where it is temporary: removed when the cluster stops)."""
    if run_dir is not None:
        inside = Path(run_dir).resolve() / RAY_DIR
        if len(os.fsencode(inside)) <= MAX_RAY_DIR_BYTES:
            inside.mkdir(mode=0o700, parents=True, exist_ok=True)
            os.chmod(inside, 0o700)
            return inside, False
        fallback = ray_temp_fallback(run_dir)
        if _fresh_private_dir(fallback):
            return fallback, True
    return Path(tempfile.mkdtemp(prefix=f"rp-ray-{_uid()}-{os.getpid()}-", dir=_short_temp_base())), True


def _write_secret(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        os.fchmod(fd, 0o600)
        f.write(text)


def _reset_token_cache(ray: Any) -> None:
    loader = getattr(ray._raylet, "AuthenticationTokenLoader", None)  # Ray >= 2.5x; older Rays have no tokens
    if loader is not None and hasattr(loader, "reset_cache"):
        loader.instance().reset_cache()


@contextlib.contextmanager
def _private_ray_files(ray: Any, run_dir: str | Path | None) -> Iterator[Path]:
    """The session folder of a private cluster (`private_ray_dir`), holding a fresh token that the
    cluster's processes and this one read (RAY_AUTH_TOKEN_PATH), so that Ray writes no
    ``~/.ray/auth_token``. At the end the variable is restored, the token file removed, and a temporary
    folder removed whole. A token the user set (RAY_AUTH_TOKEN, RAY_AUTH_TOKEN_PATH) is left alone."""
    folder, temporary = private_ray_dir(run_dir)
    token_file = None
    try:
        if not any(os.environ.get(name) for name in _TOKEN_ENVS):
            token_file = folder / "auth_token"
            atomic_save(token_file, lambda tmp: _write_secret(tmp, secrets.token_hex(32)))
            os.environ[_TOKEN_PATH_ENV] = str(token_file)
            _reset_token_cache(ray)  # this process may hold the token of an earlier cluster
        yield folder
    finally:
        if token_file is not None:
            os.environ.pop(_TOKEN_PATH_ENV, None)
            _reset_token_cache(ray)
            token_file.unlink(missing_ok=True)
        if temporary:
            shutil.rmtree(folder, ignore_errors=True)


def _start_local_ray(ray: Any, temp_dir: Path) -> None:
    """A new Ray cluster on this machine for this run only: no dashboard, its files in `temp_dir`, and
    the node address 127.0.0.1, so that every server Ray starts (GCS, raylet, object manager, workers,
    agents) listens on the loopback interface only. This process installs no Ray crash handler, which
    would print a stack trace for every SIGTERM."""
    constants = ray._private.ray_constants
    saved_env = os.environ.get(_RAY_LOOPBACK_ENV)
    saved_flags = constants.ENABLE_RAY_CLUSTER, constants.RAY_DISABLE_FAILURE_SIGNAL_HANDLER
    os.environ[_RAY_LOOPBACK_ENV] = "0"  # read by the processes Ray starts
    constants.ENABLE_RAY_CLUSTER = False  # read by this process (at `import ray`: maybe imported already)
    constants.RAY_DISABLE_FAILURE_SIGNAL_HANDLER = True  # read when ray.init connects this driver
    try:
        ray.init(address="local", include_dashboard=False, _node_ip_address=LOOPBACK, _temp_dir=str(temp_dir),
                 log_to_driver=False, configure_logging=False)
        os.chmod(temp_dir, 0o700)  # Ray opens it to every user (0777), as it does /tmp/ray for shared use
    finally:
        constants.ENABLE_RAY_CLUSTER, constants.RAY_DISABLE_FAILURE_SIGNAL_HANDLER = saved_flags
        if saved_env is None:
            os.environ.pop(_RAY_LOOPBACK_ENV, None)
        else:
            os.environ[_RAY_LOOPBACK_ENV] = saved_env


def _init_ray(ray: Any, address: str | None, run_dir: str | Path | None, stack: contextlib.ExitStack) -> bool:
    """Connect to (or start) the cluster `address` names; `stack` gets what undoes it (ray.shutdown, files).
    -> whether it is a private cluster, started here (and stopped, with its tasks, by ray.shutdown)."""
    address = address or os.environ.get("RAY_ADDRESS") or None
    main_thread = threading.current_thread() is threading.main_thread()
    sigterm = signal.getsignal(signal.SIGTERM) if main_thread else None
    try:
        if address in (None, "local"):
            _start_local_ray(ray, stack.enter_context(_private_ray_files(ray, run_dir)))
        else:
            if address != "auto":
                check_ray_address(address)
            ray.init(address=address, log_to_driver=False, configure_logging=False)
    except (ConnectionError, RuntimeError, ValueError) as e:
        ray.shutdown()  # stop whatever part of a local cluster had started
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise BackendError(f"cannot connect to Ray at {address or '(new local cluster)'}: {first}") from None
    except SystemExit as e:
        # ray.init's own SIGTERM handler (sys.exit(15)) fired while it ran: stop what it started, then hand
        # the signal to the handler that was there before (the CLI's: a clean "terminated", exit 143).
        if not main_thread or e.code != signal.SIGTERM:
            raise
        ray.shutdown()
        signal.signal(signal.SIGTERM, sigterm)
        signal.raise_signal(signal.SIGTERM)
        raise
    else:
        stack.callback(ray.shutdown)  # before the files go (the stack unwinds last in, first out)
        return address in (None, "local")
    finally:
        if main_thread and sigterm is not None:
            signal.signal(signal.SIGTERM, sigterm)  # ray.init replaces it with sys.exit


def _ray(
    fn: Callable[[Item], Result], items: list[Item], workers: int, address: str | None, fresh_process: bool,
    run_dir: str | Path | None = None,
) -> Iterator[tuple[Item, Result]]:
    ray = _import_ray()
    with contextlib.ExitStack() as stack:
        private = _init_ray(ray, address, run_dir, stack) if not ray.is_initialized() else False
        pending: dict[Any, Any] = {}
        try:
            limit = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
            remote_fn = ray.remote(num_cpus=1, max_retries=0, max_calls=1 if fresh_process else 0)(fn)
            queue = iter(items)
            for item in queue:
                pending[remote_fn.remote(item)] = item
                if len(pending) >= limit:
                    break
            while pending:
                (ref,), _ = ray.wait(list(pending), num_returns=1)
                item = pending.pop(ref)
                result = ray.get(ref)
                nxt = next(queue, _END)
                if nxt is not _END:
                    pending[remote_fn.remote(nxt)] = nxt
                yield item, result
        finally:
            # A private cluster stops its tasks as it shuts down. On another, cancel the tasks still
            # running: force-cancelling one that is finishing can fail a check in Ray's driver, which
            # aborts this process (Ray 2.61: "Tried to complete task that was not pending").
            if pending and not private:
                _, running = ray.wait(list(pending), num_returns=len(pending), timeout=0)
                for ref in running:
                    ray.cancel(ref, force=True)


_END = object()
