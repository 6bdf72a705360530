"""The errors of the execution backends."""

from __future__ import annotations

from rope_planning.errors import RopePlanningError


class BackendError(RopePlanningError):
    """A backend that cannot be used (unknown name, Ray not installed, cluster unreachable)."""



class WorkerDied(BackendError):
    """A local worker process died mid-item (segfault, os._exit, out-of-memory kill): the pool is broken.
    `exit_codes`: pid -> exit code (negative: signal) of each worker that died on its own, not
    stopped by the pool afterwards; the caller can map a pid to the item it ran."""

    def __init__(self, message: str, exit_codes: dict[int, int | None]):
        super().__init__(message)
        self.exit_codes = exit_codes
