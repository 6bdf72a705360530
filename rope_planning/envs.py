"""gymnasium registration: one env per task with a `gym_id` (`gymnasium.make("rope_planning/Dragging-v0")`,
`"rope_planning/Dual-v0"`). Registered when `rope_planning` is imported (gymnasium 1.x no longer reads plugin
entry points).
Each env samples a new scene of `kind` ("free", "cluttered" or "blocked") from the task's seeded
generator at every reset, unless given one (`scene=` here, or `reset(options={"scene": s})`);
`reset(options={"kind": "blocked"})` picks the kind of one episode. Episodes are truncated after
`max_episode_steps` (default 50, gymnasium's TimeLimit). The env is `RopeEnv` (sim/rope_env.py):
spaces, units and the out-of-range action rule are documented there and in docs/tasks.md.
`goal_conditioned=True` makes it a `GoalRopeEnv` (sim/goal_env.py): gymnasium's goal-conditioned `Dict`
observation and `compute_reward(achieved_goal, desired_goal, info)`, `reward_type` "sparse" or "dense".

    env = gymnasium.make("rope_planning/Dual-v0", kind="blocked", render_mode="rgb_array")
    state, info = env.reset(seed=0)
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

MAX_EPISODE_STEPS = 50


def env_tasks() -> dict[str, str]:
    """gymnasium env id -> task name, of every registered task with a `gym_id`."""
    from rope_planning.tasks import task_class, task_names

    return {cls.gym_id: name for name in task_names() if (cls := task_class(name)).gym_id}


def make_rope_env(task: str = "dragging", kind: str = "cluttered", scene: Any = None,
                  task_options: dict[str, Any] | None = None, host: str = "127.0.0.1", goal_conditioned: bool = False,
                  reward_type: str | None = None, **keywords: Any) -> Any:
    """A `RopeEnv` of `task` that samples `kind` scenes, or plays `scene` (a Scene or a scene JSON file,
    whose own task config is used) at every reset. `host`: where the "human" meshcat view listens.
    `keywords`: the env's `EnvOptions` (sim/env_options.py) `render_mode`, `width`, `height`,
    `max_episode_steps` and `measure_penetration` (default True here: info["penetration"] in metres;
    False: NaN, "not measured", a little faster). `goal_conditioned`: a `GoalRopeEnv` (Dict observation,
    `compute_reward`) whose `reward_type` is "sparse" (default) or "dense"; the flat env takes no reward_type."""
    from rope_planning.scenes import SCENE_KINDS, Scene, generate_scene
    from rope_planning.sim.env_options import EnvOptions
    from rope_planning.sim.goal_env import GoalRopeEnv
    from rope_planning.sim.rope_env import RopeEnv
    from rope_planning.tasks import make_task

    if kind not in SCENE_KINDS:
        raise ValueError(f"unknown scene kind {kind!r} (expected one of {', '.join(SCENE_KINDS)})")
    if reward_type is not None and not goal_conditioned:
        raise ValueError("reward_type is an option of the goal-conditioned env (goal_conditioned=True); "
                         "the flat env's reward is minus the goal distance")
    if isinstance(scene, (str, Path)):
        scene = Scene.load(scene)
    if scene is not None and scene.task != task:
        raise ValueError(f"scene is a {scene.task} scene, the env's task is {task}")
    t = scene.make_task() if scene is not None else make_task(task, options=task_options)
    view = None
    if keywords.get("render_mode") == "human":
        from rope_planning.viz.live_env_view import LiveEnvView

        view = LiveEnvView(host)
    source = functools.partial(generate_scene, t) if scene is None else None
    options = EnvOptions(**{"measure_penetration": True, **keywords}, scene_source=source, scene_kind=kind,
                         human_view=view)
    if goal_conditioned:
        return GoalRopeEnv(t, scene, options, reward_type=reward_type or "sparse")
    return RopeEnv(t, scene, options)


def register_envs() -> None:
    """Register the envs of the registered tasks with gymnasium (again: no-op for an env already registered)."""
    from gymnasium.envs.registration import register, registry

    for env_id, task in env_tasks().items():
        if env_id not in registry:
            register(id=env_id, entry_point="rope_planning.envs:make_rope_env", kwargs={"task": task},
                     max_episode_steps=MAX_EPISODE_STEPS)
