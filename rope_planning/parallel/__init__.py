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
  `ray_backend._start_local_ray`), and stopped at the end. That cluster's session files (sockets, logs) and its
  authentication token live in ``RUN/.ray`` (`run_dir`: the run's output folder), or, where that path
  is too long for Ray's Unix sockets, in ``/tmp/rp-ray-UID-HASH`` (of the run folder's path), removed
  at the end (`ray_files.private_ray_dir`); never in ``~/.ray`` or ``/tmp/ray``. Ray is an optional extra:
  ``pip install rope_planning[ray]``. At most ``workers`` tasks are in flight at once
  (``workers=0``: as many as the cluster has CPUs).

`fn` must be a module-level function of an importable module (it is pickled by reference), and
for ``ray`` that module must be installed on the cluster's nodes.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

from rope_planning.parallel.backend_errors import BackendError, WorkerDied
from rope_planning.parallel.local import run_local
from rope_planning.parallel.ray_backend import CONNECT_TIMEOUT_S, LOOPBACK, check_ray_address, run_ray
from rope_planning.parallel.ray_files import MAX_RAY_DIR_BYTES, RAY_DIR, private_ray_dir, ray_temp_fallback

__all__ = [
    "BACKENDS", "CONNECT_TIMEOUT_S", "LOOPBACK", "MAX_RAY_DIR_BYTES", "RAY_DIR", "BackendConfig", "BackendError",
    "WorkerDied", "check_ray_address", "imap_unordered", "private_ray_dir", "ray_temp_fallback",
]

BACKENDS = ("local", "ray")

Item = TypeVar("Item")
Result = TypeVar("Result")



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
        return run_local(fn, list(items), workers, fresh_process)
    if backend == "ray":
        if workers < 0:
            raise BackendError(f"workers must be 0 (all cluster CPUs) or more for the ray backend, got {workers}")
        return run_ray(fn, list(items), workers, address, fresh_process, run_dir)
    raise BackendError(f"unknown backend {backend!r} (expected one of {', '.join(BACKENDS)})")
