"""The ``local`` backend: a spawn-method process pool (or this process for ``workers=1``), results as they finish."""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

from rope_planning.parallel.backend_errors import WorkerDied

Item = TypeVar("Item")
Result = TypeVar("Result")


def run_local(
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
