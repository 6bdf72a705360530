"""The ``ray`` backend: tasks on a Ray cluster (an address, ``auto``, or a private cluster on this machine
bound to 127.0.0.1), at most ``workers`` in flight, results as they finish."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from rope_planning.parallel.backend_errors import BackendError
from rope_planning.parallel.ray_files import private_ray_files

Item = TypeVar("Item")
Result = TypeVar("Result")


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
            _start_local_ray(ray, stack.enter_context(private_ray_files(ray, run_dir)))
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


def run_ray(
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
