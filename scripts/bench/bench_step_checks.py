"""Cost of RopeEnv's per-physics-step health checks (rope_planning/sim/substep_health.py).

    python scripts/bench/bench_step_checks.py [--actions 100] [--rounds 12]

Per task: the same valid random actions (drawn along the trajectory they are executed on) replayed
from the scene's start with `SubstepMonitor.update` on and off, interleaved rounds, best CPU time
of each (process time: other jobs on a shared machine count less). Prints one JSON line per task.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from rope_planning.scenes import generate_scene
from rope_planning.sim import RopeEnv
from rope_planning.tasks.feasibility import sample_valid_action
from rope_planning.tasks import make_task


def overhead(task_name: str, n_actions: int, rounds: int) -> dict:
    task = make_task(task_name)
    scene = generate_scene(task, "cluttered", seed=1)
    env = RopeEnv(task, scene)
    state, _ = env.reset()
    rng, world = np.random.default_rng(0), scene.collision_world()
    actions, a = [], None
    for _ in range(n_actions):
        a = sample_valid_action(task, state, rng, world, a, repeat_prob=0.8)
        actions.append(a)
        state = env.step(a)[0]
    update = env.substeps.update
    best = {"with_checks": float("inf"), "without": float("inf")}
    for _ in range(rounds):
        for mode in best:
            env.substeps.update = update if mode == "with_checks" else (lambda data: None)
            env.reset()
            t0 = time.process_time()
            for a in actions:
                env.step(a)
            best[mode] = min(best[mode], time.process_time() - t0)
    env.substeps.update = update
    return {"task": task_name, "rope_model": getattr(task.sim, "rope_model", "flexcomp"),
            "actions_per_s_with_checks": n_actions / best["with_checks"],
            "actions_per_s_without": n_actions / best["without"],
            "overhead": best["with_checks"] / best["without"] - 1.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--actions", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=12)
    ap.add_argument("--tasks", default="dragging,dual")
    args = ap.parse_args()
    for name in args.tasks.split(","):
        print(json.dumps(overhead(name, args.actions, args.rounds)), flush=True)


if __name__ == "__main__":
    main()
