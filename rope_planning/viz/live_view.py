"""Live meshcat view: a meshcat server on 127.0.0.1 (or an explicit host), stopped with Ctrl-C."""

from __future__ import annotations

import signal
import sys
import threading
import time
import urllib.parse
from collections.abc import Iterator
from contextlib import contextmanager

import meshcat
import numpy as np

from rope_planning.scenes import Scene
from rope_planning.tasks import Task
from rope_planning.viz.html_export import build_scene

LOOPBACK = "127.0.0.1"


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


@contextmanager
def live_visualizer(host: str = LOOPBACK, prog: str = "rope-planning") -> Iterator[meshcat.Visualizer]:
    """A `meshcat.Visualizer` with its own server subprocess, killed when the block exits.

    The server's web viewer listens on `host` only (default 127.0.0.1, i.e. this machine); its zmq
    control socket is always on 127.0.0.1 (see `rope_planning.viz.meshcat_server`). Any other host
    prints one line on stderr when the server starts: "`prog`: warning: the viewer listens on ...". The server runs
    in its own session (Ctrl-C does not reach it), so SIGTERM is turned into KeyboardInterrupt while
    the block runs (unless a handler is set already), to kill the server on `kill` too; should this
    process die without cleaning up (SIGKILL), the server notices within a second and exits.
    """
    from rope_planning.viz.meshcat_server import exposure_warning, start_server  # lazy: `python -m` runs it

    # A handler already set (the CLI's, which raises its own KeyboardInterrupt) is kept.
    own_handler = (threading.current_thread() is threading.main_thread()
                   and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL)
    previous = signal.signal(signal.SIGTERM, _interrupt) if own_handler else None
    proc = None
    try:
        proc, zmq_url, web_url = start_server(host)
        warning = exposure_warning(prog, host, urllib.parse.urlsplit(web_url).port or 0)
        if warning:
            print(warning, file=sys.stderr, flush=True)
        yield meshcat.Visualizer(zmq_url=zmq_url)  # connects, asks the server for its web URL
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        if own_handler:
            signal.signal(signal.SIGTERM, previous)


def show_live(task: Task, scene: Scene, states: np.ndarray | None = None, fps: float = 4.0,
              seconds: float | None = None, host: str = LOOPBACK, prog: str = "rope-planning view") -> None:
    """Serve `scene` (and the animation of `states` [T, S]) until Ctrl-C, or for `seconds` if given.

    `host`: the address the web viewer listens on (default 127.0.0.1: reachable from this machine
    only; "0.0.0.0" exposes it on every interface, with a warning on stderr that names `prog`).
    """
    with live_visualizer(host, prog) as vis:
        build_scene(vis, task, scene, states, fps)
        print(f"live meshcat view of a {task.name} scene: {vis.url()}  (Ctrl-C to stop)", flush=True)
        end = None if seconds is None else time.monotonic() + seconds
        try:
            while end is None or time.monotonic() < end:
                time.sleep(0.2)
        except KeyboardInterrupt as e:
            if type(e) is not KeyboardInterrupt:  # Ctrl-C ends the view; a subclass (the CLI's SIGTERM) goes on
                raise
