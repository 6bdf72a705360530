"""Live meshcat view: meshcat's own server on 127.0.0.1, open in a browser, stopped with Ctrl-C."""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import meshcat
import numpy as np

from rope_planning.scenes import Scene
from rope_planning.tasks import Task
from rope_planning.viz.html_export import build_scene


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


@contextmanager
def live_visualizer() -> Iterator[meshcat.Visualizer]:
    """A `meshcat.Visualizer` with its server subprocess (127.0.0.1), killed when the block exits.

    The server runs in its own session (Ctrl-C does not reach it), so SIGTERM is turned into
    KeyboardInterrupt while the block runs, to kill the server on `kill` too.
    """
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _interrupt) if main_thread else None
    vis = meshcat.Visualizer()
    try:
        yield vis
    finally:
        proc = vis.window.server_proc
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


def show_live(task: Task, scene: Scene, states: np.ndarray | None = None, fps: float = 4.0,
              seconds: float | None = None) -> None:
    """Serve `scene` (and the animation of `states` [T, S]) until Ctrl-C, or for `seconds` if given."""
    with live_visualizer() as vis:
        build_scene(vis, task, scene, states, fps)
        print(f"live meshcat view of a {task.name} scene: {vis.url()}  (Ctrl-C to stop)", flush=True)
        end = None if seconds is None else time.monotonic() + seconds
        try:
            while end is None or time.monotonic() < end:
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass
