"""How a `RopeEnv` is made beyond its task and scene: penetration measurement, rendering, episode length and
where new scenes come from (`EnvOptions`), and what the "human" render mode draws into (`HumanView`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from rope_planning.tasks.base import Task


class HumanView(Protocol):
    """What render_mode "human" draws into (rope_planning.viz.live_env_view.LiveEnvView: meshcat)."""

    def show(self, task: Task, scene: Any, state: np.ndarray) -> None: ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class EnvOptions:
    """`measure_penetration`: info["penetration"] in metres (False: NaN, "not measured", a little faster);
    `render_mode`: "rgb_array", "human" or None; `max_episode_steps`: truncate after that many steps (None:
    never); `scene_source(kind, seed) -> Scene`: a new scene of `scene_kind` at every reset without one;
    `human_view`: what "human" draws into; `width` x `height`: the "rgb_array" frame size (pixels)."""

    measure_penetration: bool = False
    render_mode: str | None = None
    max_episode_steps: int | None = None
    scene_source: Callable[[str, int], Any] | None = None
    scene_kind: str = "cluttered"
    human_view: HumanView | None = None
    width: int = 640
    height: int = 480
