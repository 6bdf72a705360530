"""Physics quality of the rope simulation: NaN, stretch, penetration and speed over random actions.

    rope-planning check physics --actions 1000                # the shipped settings, both tasks
    rope-planning check physics --sweep --actions 300         # timestep / solref sweep
    rope-planning check physics --actions 2000 --seed 0 1 2 3 4   # several seeds, then the worst
    rope-planning check physics --probes                      # rope probes, old flexcomp vs shipped

`--probes` (rope_planning.scenes.physics_probes): capstan, caught-on-a-hook stretch, tunnelling,
cantilever sag and speed, one JSON line per (task, rope): the old flexcomp, then the task's settings.

Random valid actions (repeat probability 0.7) in cluttered scenes, a fresh scene every 20 actions
(scene seeds seed * 10000 + k); a scene ends early at a NaN or when a grasp drops the rope (counted
in `nan` / `dropped`; the dropping action's stretch counts, its end state does not). Stretch and
contact depth are maxima over every physics step inside each action (RopeEnv's per-step checks);
`stretch_end_max` is the end-of-action figure alone.
Prints one JSON line per (task, setting, seed) and, with several seeds, one "worst" line per
(task, setting): maxima (counts: sums) over the seeds. docs/physics.md records the figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

from rope_planning.scenes import generate_scene
from rope_planning.sim import RopeEnv
from rope_planning.tasks.feasibility import sample_valid_action
from rope_planning.scenes.physics_probes import flexcomp_sim, run_probes
from rope_planning.tasks import SimConfig, make_task


def measure(task_name: str, sim: SimConfig, n_actions: int, seed: int = 0, per_scene: int = 20) -> dict:
    task = make_task(task_name, sim=sim)
    rng = np.random.default_rng(seed)
    stretch, length, pen, speed, weld = [], [], [], [], []
    stretch_end, depth, grip_depth, where = [], [], [], []
    nan = unstable = warned = dropped = 0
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
            if info.get("dropped"):  # the grasp let go (sim/grasp.py): the rest of this scene is a falling rope
                dropped += 1
                unstable += not info["stable"]
                stretch.append(info["stretch"])
                stretch_end.append(info["stretch_end"])
                depth.append(info["contact_depth"])
                grip_depth.append(info["gripper_depth"])
                where.append(scene.seed)
                break
            stretch.append(info["stretch"])
            stretch_end.append(info["stretch_end"])
            depth.append(info["contact_depth"])
            grip_depth.append(info["gripper_depth"])
            warned += bool(info["warnings"])
            where.append(scene.seed)
            rope = task.rope_points(state)
            length.append(np.linalg.norm(np.diff(rope, axis=0), axis=1).sum() / task.rope.length - 1.0)
            pen.append(info["penetration"])
            speed.append(info["speed"])
            weld.append(info["weld_error"])
            unstable += not info["stable"]
    s, p = np.array(stretch), np.array(pen)
    return {
        "task": task_name, "seed": seed, "timestep": sim.timestep, "equality_solref": list(sim.equality_solref),
        "iterations": sim.iterations, "actions": n_actions, "nan": nan, "unstable": unstable,
        "mujoco_warnings": warned, "dropped": dropped,
        "stretch_over_5pct": int(np.sum(s > 0.05)), "stretch_over_15pct": int(np.sum(s > 0.15)),
        "stretch_max": float(s.max()), "stretch_max_scene_seed": int(where[int(s.argmax())]),
        "stretch_end_max": float(np.max(stretch_end)), "stretch_p99": float(np.quantile(s, 0.99)),
        "contact_depth_max_m": float(np.max(depth)), "gripper_depth_max_m": float(np.max(grip_depth)),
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
    ap.add_argument("--seed", type=int, nargs="+", default=[0], help="one or more seeds (default 0)")
    ap.add_argument("--probes", action="store_true", help="rope physics probes, old flexcomp and shipped rope")
    args = ap.parse_args()
    if args.probes:
        for name in args.tasks.split(","):
            task = make_task(name)
            for sim in (flexcomp_sim(task), task.sim):
                print(json.dumps(run_probes(task, sim)), flush=True)
        return
    for name in args.tasks.split(","):
        settings = [make_task(name).sim]
        if args.sweep:
            settings = [dataclasses.replace(settings[0], timestep=dt, equality_solref=ref)
                        for dt in (0.002, 0.004, 0.008) for ref in ((0.004, 1.0), (0.01, 1.0), (0.02, 1.0))]
        for sim in settings:
            runs = []
            for seed in args.seed:
                runs.append(measure(name, sim, args.actions, seed=seed))
                print(json.dumps(runs[-1]), flush=True)
            if len(runs) > 1:
                print(json.dumps(worst(runs)), flush=True)


def worst(runs: list[dict]) -> dict:
    """One line over several seeds: counts summed, `*_max` maxima (with the seed that gave them)."""
    out = {"task": runs[0]["task"], "seeds": [r["seed"] for r in runs], "worst_over_seeds": True,
           "timestep": runs[0]["timestep"]}
    for key in ("actions", "nan", "unstable", "mujoco_warnings", "dropped", "stretch_over_5pct", "stretch_over_15pct"):
        out[key] = sum(r[key] for r in runs)
    for key in [k for k in runs[0] if k.endswith("_max") or k.endswith("_max_m") or k == "stretch_p99"]:
        top = max(runs, key=lambda r: r[key])
        out[key], out[f"{key}_seed"] = top[key], top["seed"]
    out["stretch_max_scene_seed"] = max(runs, key=lambda r: r["stretch_max"])["stretch_max_scene_seed"]
    out["actions_per_s"] = float(np.mean([r["actions_per_s"] for r in runs]))
    return out


if __name__ == "__main__":
    main()
