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
  `_start_local_ray`), and stopped at the end. Ray is an optional extra:
  ``pip install rope_planning[ray]``. At most ``workers`` tasks are in flight at once
  (``workers=0``: as many as the cluster has CPUs).

`fn` must be a module-level function of an importable module (it is pickled by reference), and
for ``ray`` that module must be installed on the cluster's nodes.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import socket
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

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
    a private Ray on this machine) and `fresh_process` (every item in a new worker process)."""

    workers: int = 1
    backend: str = "local"
    address: str | None = None
    fresh_process: bool = False

    def imap(self, fn: Callable[[Item], Result], items: Iterable[Item]) -> Iterator[tuple[Item, Result]]:
        """`imap_unordered(fn, items)` with these settings."""
        return imap_unordered(fn, items, self.workers, self.backend, self.address, self.fresh_process)


def imap_unordered(
    fn: Callable[[Item], Result],
    items: Iterable[Item],
    workers: int = 1,
    backend: str = "local",
    address: str | None = None,
    fresh_process: bool = False,
) -> Iterator[tuple[Item, Result]]:
    """Yield ``(item, fn(item))`` for every item, in the order they finish.

    `fresh_process`: run every item in a new worker process (even with ``workers=1``), so no item
    sees state left by another (process-wide random generators, caches); costs a process start
    and the imports per item.

    An exception raised by `fn` propagates out of the iterator; callers that want to survive one
    bad item catch inside `fn`. An exception, closing the iterator early (break) or Ctrl-C stops
    the rest: queued work is cancelled and local workers busy with an item are terminated.
    """
    if backend == "local":
        if workers < 1:
            raise BackendError(f"workers must be at least 1 for the local backend, got {workers}")
        return _local(fn, list(items), workers, fresh_process)
    if backend == "ray":
        if workers < 0:
            raise BackendError(f"workers must be 0 (all cluster CPUs) or more for the ray backend, got {workers}")
        return _ray(fn, list(items), workers, address, fresh_process)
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


def _start_local_ray(ray: Any) -> None:
    """A new Ray cluster on this machine for this run only: no dashboard, and the node address
    127.0.0.1, so that every server Ray starts (GCS, raylet, object manager, workers, agents) listens
    on the loopback interface only."""
    constants = ray._private.ray_constants
    saved_env, saved_flag = os.environ.get(_RAY_LOOPBACK_ENV), constants.ENABLE_RAY_CLUSTER
    os.environ[_RAY_LOOPBACK_ENV] = "0"  # read by the processes Ray starts
    constants.ENABLE_RAY_CLUSTER = False  # read by this process (at `import ray`: maybe imported already)
    try:
        ray.init(address="local", include_dashboard=False, _node_ip_address=LOOPBACK,
                 log_to_driver=False, configure_logging=False)
    finally:
        constants.ENABLE_RAY_CLUSTER = saved_flag
        if saved_env is None:
            os.environ.pop(_RAY_LOOPBACK_ENV, None)
        else:
            os.environ[_RAY_LOOPBACK_ENV] = saved_env


def _init_ray(ray: Any, address: str | None) -> None:
    address = address or os.environ.get("RAY_ADDRESS") or None
    main_thread = threading.current_thread() is threading.main_thread()
    sigterm = signal.getsignal(signal.SIGTERM) if main_thread else None
    try:
        if address in (None, "local"):
            _start_local_ray(ray)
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
    finally:
        if main_thread and sigterm is not None:
            signal.signal(signal.SIGTERM, sigterm)  # ray.init replaces it with sys.exit


def _ray(
    fn: Callable[[Item], Result], items: list[Item], workers: int, address: str | None, fresh_process: bool
) -> Iterator[tuple[Item, Result]]:
    ray = _import_ray()
    started_here = not ray.is_initialized()
    if started_here:
        _init_ray(ray, address)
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
        for ref in pending:
            ray.cancel(ref, force=True)
        if started_here:
            ray.shutdown()


_END = object()
