"""Physics quality of the rope simulation: NaN, stretch, penetration and speed over random actions.

    python scripts/physics_check.py --actions 1000                # the shipped settings, both tasks
    python scripts/physics_check.py --sweep --actions 300         # timestep / solref sweep

Random valid actions (repeat probability 0.7) in cluttered scenes, a fresh scene every 20 actions.
Prints one JSON line per (task, setting); docs/physics.md records the figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

from rope_planning.scenes import generate_scene
from rope_planning.sim import RopeEnv, sample_valid_action
from rope_planning.tasks import SimConfig, make_task


def measure(task_name: str, sim: SimConfig, n_actions: int, seed: int = 0, per_scene: int = 20) -> dict:
    task = make_task(task_name, sim=sim)
    rng = np.random.default_rng(seed)
    stretch, length, pen, speed, weld = [], [], [], [], []
    nan = unstable = 0
    sim_time = 0.0
    for k in range(0, n_actions, per_scene):
        scene = generate_scene(task, "cluttered", seed=seed * 10_000 + k)
        env = RopeEnv(task, scene, measure_penetration=True)
        state, _ = env.reset()
        world = scene.collision_world()
        action = None
        for _ in range(min(per_scene, n_actions - k)):
            action = sample_valid_action(task, state, rng, world, action, repeat_prob=0.7)
            t0 = time.perf_counter()
            state, _, _, _, info = env.step(action)
            sim_time += time.perf_counter() - t0
            if not np.isfinite(state).all():
                nan += 1
                break
            stretch.append(info["stretch"])
            rope = task.rope_points(state)
            length.append(np.linalg.norm(np.diff(rope, axis=0), axis=1).sum() / task.rope.length - 1.0)
            pen.append(info["penetration"])
            speed.append(info["speed"])
            weld.append(info["weld_error"])
            unstable += not info["stable"]
    s, p = np.array(stretch), np.array(pen)
    return {
        "task": task_name, "timestep": sim.timestep, "equality_solref": list(sim.equality_solref),
        "iterations": sim.iterations, "actions": n_actions, "nan": nan, "unstable": unstable,
        "stretch_max": float(s.max()), "stretch_p99": float(np.quantile(s, 0.99)),
        "stretch_mean": float(s.mean()), "length_stretch_max": float(np.max(np.abs(length))),
        "penetration_max_m": float(p.max()),
        "rope_radius_m": task.rope.radius, "speed_max": float(np.max(speed)),
        "weld_error_max_m": float(np.max(weld)),
        "actions_per_s": n_actions / sim_time,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--actions", type=int, default=1000)
    ap.add_argument("--tasks", default="dragging,dual")
    ap.add_argument("--sweep", action="store_true", help="sweep timestep and gripper-weld solref")
    args = ap.parse_args()
    for name in args.tasks.split(","):
        settings = [make_task(name).sim]
        if args.sweep:
            settings = [dataclasses.replace(settings[0], timestep=dt, equality_solref=ref)
                        for dt in (0.002, 0.004, 0.008) for ref in ((0.004, 1.0), (0.01, 1.0), (0.02, 1.0))]
        for sim in settings:
            print(json.dumps(measure(name, sim, args.actions)), flush=True)


if __name__ == "__main__":
    main()
