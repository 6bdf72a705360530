"""Execution backends: run one function over many items in parallel, results as they finish.

`imap_unordered(fn, items, workers, backend)` is the one entry point. Results come back in
completion order, so a caller that wants determinism must make each result depend only on its
item (the item carries its own seed), never on which worker ran it or when.

Backends:
- ``local``: a ``concurrent.futures.ProcessPoolExecutor`` with the ``spawn`` start method (safe with
  MuJoCo, torch and OMPL threads); ``workers=1`` runs in this process, with no pool at all.
- ``ray``: tasks on a Ray cluster, ``ray.init(address=address)`` (``None``: Ray's rule, i.e.
  ``RAY_ADDRESS``, else a cluster started on this machine, else a new local one). Ray is an
  optional extra: ``pip install rope_planning[ray]``. At most ``workers`` tasks are
  in flight at once (``workers=0``: as many as the cluster has CPUs).

`fn` must be a module-level function of an importable module (it is pickled by reference), and
for ``ray`` that module must be installed on the cluster's nodes.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

from rope_planning.errors import RopePlanningError

BACKENDS = ("local", "ray")

Item = TypeVar("Item")
Result = TypeVar("Result")


class BackendError(RopePlanningError):
    """A backend that cannot be used (unknown name, Ray not installed, cluster unreachable)."""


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
            raise BackendError(f"--workers must be at least 1 for the local backend, got {workers}")
        return _local(fn, list(items), workers, fresh_process)
    if backend == "ray":
        if workers < 0:
            raise BackendError(f"--workers must be 0 (all cluster CPUs) or more, got {workers}")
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
                    raise BackendError("a worker process died (killed, out of memory, or a crash in native "
                                       "code); work finished so far is kept") from None
                yield item, result
        finished = True
    finally:
        if finished:
            pool.shutdown(wait=True)
        else:  # interrupted or failed: stop the trials in flight instead of waiting for them
            _terminate_workers(pool)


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


def _ray(
    fn: Callable[[Item], Result], items: list[Item], workers: int, address: str | None, fresh_process: bool
) -> Iterator[tuple[Item, Result]]:
    ray = _import_ray()
    started_here = not ray.is_initialized()
    if started_here:
        try:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
        except (ConnectionError, RuntimeError, ValueError) as e:
            raise BackendError(f"cannot connect to Ray at {address or '(new local cluster)'}: {e}") from None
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


def add_backend_arguments(parser: argparse.ArgumentParser, default_workers: int = 1) -> None:
    """Add ``--workers --backend --address`` to a command that runs work through `imap_unordered`."""
    parser.add_argument(
        "--workers",
        type=int,
        default=default_workers,
        help=f"parallel processes (local) or tasks in flight (ray; 0 = all cluster CPUs); "
        f"default {default_workers}",
    )
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="local: processes on this machine; ray: an existing Ray cluster (needs the ray extra)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="Ray cluster address (HOST:PORT, or 'auto'); without it, RAY_ADDRESS, a cluster "
        "running on this machine, or a new local one",
    )
