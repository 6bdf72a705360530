"""Simulator and collection throughput.

    python scripts/bench/bench_sim.py [--actions 200] [--trajectories 40] [--steps 10]

Prints, per task: actions/s through `RopeEnv.step()` and through a bare `mujoco.mj_step` loop on the
same model replaying the same gripper motion (mocap update + mj_step only; ratio target >= 0.9), and
dataset collection
throughput (trajectories/s) with 1 and 2 worker processes. Figures go in docs/performance.md.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import mujoco
import numpy as np

from rope_planning.data import CollectConfig, collect_dataset
from rope_planning.parallel import BackendConfig
from rope_planning.scenes import generate_scene
from rope_planning.sim import RopeEnv
from rope_planning.tasks.feasibility import sample_valid_action
from rope_planning.tasks import make_task


def step_rate(task_name: str, n_actions: int, rounds: int = 5) -> dict:
    task = make_task(task_name)
    scene = generate_scene(task, "cluttered", seed=1)
    env = RopeEnv(task, scene)
    state, _ = env.reset()
    rng = np.random.default_rng(0)
    world = scene.collision_world()
    actions, a = [], None
    for _ in range(n_actions):  # actions drawn up front: we time the simulator, not the sampler
        a = sample_valid_action(task, state, rng, world, a, repeat_prob=0.8)
        actions.append(a)
    m, d = env.model, env.data
    substeps = round(task.options.action_duration / m.opt.timestep)
    state = scene.start
    paths = []
    for a in actions:
        start, target = task.grippers(state), task.gripper_targets(state, a)
        paths.append(start[None] + (np.arange(1, substeps + 1) / substeps)[:, None, None] * (target - start)[None])
        state = task.pack(target, task.rope_points(state))
    t_env = t_bare = float("inf")
    for _ in range(rounds):  # interleaved rounds, best of each: the machine is shared and noisy
        env.reset()
        t0 = time.perf_counter()
        for a in actions:
            env.step(a)
        t_env = min(t_env, time.perf_counter() - t0)
        state, _ = env.reset()
        t0 = time.perf_counter()
        mocap = d.mocap_pos
        for path in paths:  # the same gripper motion with nothing but the mocap update around mj_step
            for p in path:
                mocap[:] = p
                mujoco.mj_step(m, d)
        t_bare = min(t_bare, time.perf_counter() - t0)
    return {"task": task_name, "timestep_s": m.opt.timestep, "substeps_per_action": substeps,
            "env_actions_per_s": n_actions / t_env, "bare_actions_per_s": n_actions / t_bare,
            "bare_steps_per_s": n_actions * substeps / t_bare, "ratio": t_bare / t_env}


def collection_rate(task_name: str, n_traj: int, steps: int, workers: int) -> dict:
    task = make_task(task_name)
    with tempfile.TemporaryDirectory() as tmp:
        cfg = CollectConfig("cluttered", n_traj, steps, seed=0, chunk_size=max(1, n_traj // 8))
        t0 = time.perf_counter()
        collect_dataset(task, cfg, tmp, BackendConfig(workers=workers), progress=False)
        dt = time.perf_counter() - t0
    return {"task": task_name, "workers": workers, "trajectories": n_traj, "steps": steps,
            "trajectories_per_s": n_traj / dt, "actions_per_s": n_traj * steps / dt}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--actions", type=int, default=200)
    ap.add_argument("--trajectories", type=int, default=40)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--tasks", default="dragging,dual")
    args = ap.parse_args()
    for name in args.tasks.split(","):
        print(json.dumps(step_rate(name, args.actions)), flush=True)
        one = collection_rate(name, args.trajectories, args.steps, 1)
        two = collection_rate(name, args.trajectories, args.steps, 2)
        two["speedup_vs_1"] = two["trajectories_per_s"] / one["trajectories_per_s"]
        print(json.dumps(one), flush=True)
        print(json.dumps(two), flush=True)


if __name__ == "__main__":
    main()
