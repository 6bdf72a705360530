"""SIGTERM stops any command within a few seconds, cleanly when it can, for sure when it cannot.

`sigterm_stops(prefix)` (used by the CLI around a command) turns SIGTERM into `Terminated`, a
`KeyboardInterrupt`, so every cleanup path Ctrl-C takes runs: queued work is cancelled, worker
processes are terminated, the live viewer's server is stopped, and files are only ever replaced
whole (the writers write a temporary file and rename it), so nothing already written is lost.

A Python signal handler only runs when the main thread executes Python code, not while it sits in
a long native call. So the C-level handler also wakes a watchdog thread (`signal.set_wakeup_fd`):
if the process is still alive `GRACE_S` after the signal, the watchdog terminates this process's
multiprocessing children and exits with 143 at once.

Libraries that catch KeyboardInterrupt in native code and raise a new, plain one (Ray's `ray.get` and
`ray.wait` do: their signal check turns any KeyboardInterrupt into an "interrupted" status) would make
a SIGTERM look like Ctrl-C; so a KeyboardInterrupt that leaves the block after a SIGTERM arrived is
raised again as `Terminated`.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import socket
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

GRACE_S = 3.0  # clean stop allowed before the hard exit; SIGTERM must stop a command within 5 s
EXIT_TERMINATED = 143


class Terminated(KeyboardInterrupt):
    """Raised in the main thread on SIGTERM (a KeyboardInterrupt, so Ctrl-C's cleanup applies)."""


_received = threading.Event()  # set by the handler: a SIGTERM arrived while a `sigterm_stops` block ran


def _raise_terminated(signum: int, frame: object) -> None:
    _received.set()
    raise Terminated


def _hard_stop(prefix: str) -> None:
    for child in multiprocessing.active_children():
        child.terminate()
    for child in multiprocessing.active_children():
        child.join(timeout=0.5)
        if child.is_alive():
            child.kill()
    try:
        os.write(sys.stderr.fileno(), f"{prefix}: terminated (forced after {GRACE_S:g} s)\n".encode())
    except OSError:
        pass
    os._exit(EXIT_TERMINATED)


def _watch(reader: socket.socket, prefix: str, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            data = reader.recv(64)
        except OSError:
            return
        if not data:
            return
        if signal.SIGTERM in data:
            if not stop.wait(GRACE_S):
                _hard_stop(prefix)
            return


@contextmanager
def sigterm_stops(prefix: str) -> Iterator[None]:
    """While the block runs (in the main thread), SIGTERM raises `Terminated`, and forces the
    process out with exit code 143 if the block has not finished `GRACE_S` later.

    Off the main thread (where signal handlers cannot be set) this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    reader, writer = socket.socketpair()
    writer.setblocking(False)
    stop = threading.Event()
    previous_handler = signal.signal(signal.SIGTERM, _raise_terminated)
    previous_fd = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
    watchdog = threading.Thread(target=_watch, args=(reader, prefix, stop), name="sigterm-watchdog", daemon=True)
    watchdog.start()
    _received.clear()
    try:
        yield
    except KeyboardInterrupt as e:
        if _received.is_set() and not isinstance(e, Terminated):
            raise Terminated from e  # a library re-raised the SIGTERM's Terminated as a plain KeyboardInterrupt
        raise
    finally:
        stop.set()
        signal.signal(signal.SIGTERM, previous_handler)
        signal.set_wakeup_fd(previous_fd)
        writer.close()  # the watchdog's recv returns b"" and it ends
        watchdog.join(timeout=1.0)
        reader.close()
