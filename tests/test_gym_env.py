"""RopeEnv as a gymnasium environment: registration, spaces, seeding, scenes, time limit, out-of-range
actions, rendering and gymnasium's own env checker."""

import json
import os
import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rope_planning  # noqa: F401  (registers the envs)
from rope_planning.envs import env_tasks, make_rope_env
from rope_planning.errors import RopePlanningError
from rope_planning.scenes import generate_scene
from rope_planning.sim import RopeEnv
from rope_planning.tasks import make_task

ENV_TASKS = env_tasks()  # env id -> task name


@pytest.mark.parametrize("env_id", sorted(ENV_TASKS))
def test_registered_env_passes_gymnasium_check(env_id):
    env = gymnasium.make(env_id)
    assert isinstance(env.unwrapped, RopeEnv) and isinstance(env.unwrapped, gymnasium.Env)
    assert env.unwrapped.task.name == ENV_TASKS[env_id]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the unbounded observation Box is reported as a warning
        check_env(env.unwrapped, skip_render_check=True)  # rendering: test_rgb_array_frame (needs MUJOCO_GL)
    env.close()


@pytest.mark.parametrize("task_name", ["dragging", "dual"])
def test_spaces_match_the_task(task_name):
    env = make_rope_env(task_name)
    task = env.task
    assert env.observation_space.shape == (task.state_dim,) and env.observation_space.dtype == np.float64
    assert env.action_space.shape == (task.action_dim,) and env.action_space.dtype == np.float64
    np.testing.assert_allclose(env.action_space.high, task.options.max_step)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs) and obs.dtype == np.float64
    np.testing.assert_array_equal(info["goal"], env.unwrapped.goal)


def test_seeded_reset_samples_reproducible_scenes_of_the_asked_kind():
    env = make_rope_env("dragging", kind="cluttered")
    a, _ = env.reset(seed=5)
    scene_a = env.scene
    b, _ = env.reset(seed=5)
    assert np.array_equal(a, b) and env.scene.seed == scene_a.seed and env.scene.kind == "cluttered"
    env.reset(seed=6)
    assert env.scene.seed != scene_a.seed
    env.reset(options={"kind": "free"})
    assert env.scene.kind == "free" and env.scene.obstacles == []
    given = generate_scene(env.task, "blocked", seed=11)
    obs, _ = env.reset(options={"scene": given})
    assert env.scene is given and np.allclose(obs, given.start, atol=1e-6)
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"difficulty": 3})


def test_plain_env_keeps_its_scene_and_gives_the_old_info():
    """The package's own use: RopeEnv(task, scene), reset() back to the same start, info keys."""
    task = make_task("dual")
    scene = generate_scene(task, "cluttered", seed=2)
    env = RopeEnv(task, scene)
    s0, _ = env.reset()
    env.step(np.zeros(task.action_dim))
    s1, _ = env.reset()
    assert env.scene is scene and np.array_equal(s0, s1)
    _, reward, terminated, truncated, info = env.step(np.full(task.action_dim, 0.01))
    assert truncated is False and reward == -info["distance"]
    for key in ("stable", "stretch", "contact_depth", "speed", "weld_error", "grasp_force", "dropped"):
        assert key in info
    with pytest.raises(ValueError, match="needs a scene"):
        RopeEnv(task).reset()


def test_time_limit_truncates():
    env = gymnasium.make("rope_planning/Dragging-v0", max_episode_steps=3)
    env.reset(seed=0)
    flags = [env.step(np.zeros(2))[3] for _ in range(3)]
    assert flags == [False, False, True]
    direct = RopeEnv(make_task("dragging"), generate_scene(make_task("dragging"), "free", 0), max_episode_steps=2)
    assert [direct.step(np.zeros(2))[3] for _ in range(2)] == [False, True]
    direct.reset()
    assert direct.step(np.zeros(2))[3] is False
    assert gymnasium.spec("rope_planning/Dual-v0").max_episode_steps == 50


def test_out_of_range_action_is_projected_and_reported():
    env = make_rope_env("dragging", kind="free")
    env.reset(seed=1)
    step = env.task.options.max_step
    _, _, _, _, info = env.step(np.array([3 * step, 0.0]))
    assert info["action_clipped"] is True
    np.testing.assert_allclose(info["action"], [step, 0.0])
    _, _, _, _, info = env.step(np.array([0.5 * step, 0.5 * step]))  # inside the Box and the disc
    assert info["action_clipped"] is False
    np.testing.assert_array_equal(info["action"], [0.5 * step, 0.5 * step])
    _, _, _, _, info = env.step(np.array([step, step]))  # inside the Box, longer than max_step
    assert info["action_clipped"] is True and np.linalg.norm(info["action"]) == pytest.approx(step)
    with pytest.raises(RopePlanningError, match="finite"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(RopePlanningError, match="shape"):
        env.step(np.zeros(3))


def test_render_without_mode_is_none_and_human_needs_a_view():
    env = make_rope_env("dragging")
    env.reset(seed=0)
    assert env.render() is None
    task = make_task("dragging")
    with pytest.raises(RopePlanningError, match="human_view"):
        RopeEnv(task, generate_scene(task, "free", 0), render_mode="human")  # reset renders in human mode
    with pytest.raises(ValueError, match="render_mode"):
        RopeEnv(make_task("dragging"), render_mode="video")


RENDER = """
import json, sys
import gymnasium, numpy as np
import rope_planning
env = gymnasium.make(sys.argv[1], render_mode="rgb_array", width=160, height=120)
env.reset(seed=0)
try:
    frame = env.render()
except rope_planning.errors.RopePlanningError as e:
    print(json.dumps({"error": str(e)}))
    raise SystemExit(0)
green = (frame[..., 1] > frame[..., 0] + 40) & (frame[..., 1] > frame[..., 2] + 40)
print(json.dumps({"shape": frame.shape, "dtype": str(frame.dtype), "std": float(frame.std()),
                  "green": int(green.sum())}))
env.close()
env.close()
"""


def _render(env_id: str, gl: str) -> dict:
    env = {**os.environ, "MUJOCO_GL": gl}
    proc = subprocess.run([sys.executable, "-c", RENDER, env_id], capture_output=True, text=True, timeout=120,
                          env=env)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("env_id", sorted(ENV_TASKS))
def test_rgb_array_frame(env_id):
    out = _render(env_id, "egl")
    if "error" in out:
        pytest.skip(f"no EGL on this machine: {out['error']}")
    assert out["shape"] == [120, 160, 3] and out["dtype"] == "uint8"
    assert out["std"] > 5  # a picture, not a blank frame
    assert out["green"] > 0  # the goal region is drawn


def test_rgb_array_without_opengl_is_one_clear_line():
    out = _render("rope_planning/Dragging-v0", "disabled")
    assert "MUJOCO_GL=egl" in out["error"] and "\n" not in out["error"]


CHECK_ALL_MODES = """
import warnings
import gymnasium
from gymnasium.utils.env_checker import check_env
import rope_planning
warnings.simplefilter("ignore")
env = gymnasium.make("rope_planning/Dragging-v0", render_mode="rgb_array")
check_env(env.unwrapped)  # renders, then makes the env in every declared mode: rgb_array and human (meshcat)
env.close()
print("checked")
"""


def test_env_checker_with_every_render_mode():
    probe = _render("rope_planning/Dragging-v0", "egl")
    if "error" in probe:
        pytest.skip(f"no EGL on this machine: {probe['error']}")
    proc = subprocess.run([sys.executable, "-c", CHECK_ALL_MODES], capture_output=True, text=True, timeout=180,
                          env={**os.environ, "MUJOCO_GL": "egl"})
    assert proc.returncode == 0, proc.stderr
    assert "checked" in proc.stdout and "live meshcat view of the dragging env: http://127.0.0.1:" in proc.stdout
