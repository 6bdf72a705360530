"""Execution backends: local pool order-independence, error propagation, clear refusals."""

import builtins
import math
import os

import pytest

from rope_planning.parallel import BackendError, imap_unordered


def _fails_on_three(x: int) -> float:
    if x == 3:
        raise ValueError("three")
    return math.sqrt(x)


@pytest.mark.parametrize("workers", [1, 2])
def test_local_backend_returns_every_item_once(workers):
    got = dict(imap_unordered(math.sqrt, range(6), workers=workers))
    assert got == {i: math.sqrt(i) for i in range(6)}


@pytest.mark.parametrize("workers", [1, 2])
def test_local_backend_propagates_errors(workers):
    with pytest.raises(ValueError, match="three"):
        list(imap_unordered(_fails_on_three, range(5), workers=workers))


def test_refusals_are_one_line_errors(monkeypatch):
    with pytest.raises(BackendError, match="unknown backend"):
        imap_unordered(math.sqrt, [1], backend="slurm")
    with pytest.raises(BackendError, match="at least 1"):
        imap_unordered(math.sqrt, [1], workers=0)
    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray":
            raise ImportError("No module named 'ray'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(BackendError, match=r"pip install 'rope_planning\[ray\]'"):
        list(imap_unordered(math.sqrt, [1], backend="ray"))


def _dies(x: int) -> int:
    os._exit(3)


def test_a_dead_worker_is_a_clear_error():
    with pytest.raises(BackendError, match="worker process died"):
        list(imap_unordered(_dies, range(3), workers=2))


@pytest.mark.parametrize("workers", [1, 2])
def test_fresh_process_runs_each_item_in_a_new_process(workers):
    pids = dict(imap_unordered(_pid, range(4), workers=workers, fresh_process=True))
    assert len(set(pids.values())) == 4 and os.getpid() not in pids.values()


def _pid(x: int) -> int:
    return os.getpid()
