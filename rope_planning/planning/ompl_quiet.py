"""Silence the nanobind "leaked instance/type/function" report the OMPL bindings print at exit.

The ompl 2.x Python bindings leak references by design of their holders, and nanobind lists every
leaked object on stderr when the interpreter shuts down (hundreds of lines, after the program's own
output, harmless). nanobind offers no switch from Python, so an exit handler points file descriptor 2
at /dev/null once everything else (other exit handlers, logging shutdown) is done. Importing this
module before `ompl` registers the handler first, so it runs last. Set ROPE_PLANNING_NB_LEAKS=1 to
see the report.
"""

from __future__ import annotations

import atexit
import os
import sys


def _mute_stderr_at_exit() -> None:
    try:
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)
    os.close(devnull)


if not os.environ.get("ROPE_PLANNING_NB_LEAKS"):
    atexit.register(_mute_stderr_at_exit)
