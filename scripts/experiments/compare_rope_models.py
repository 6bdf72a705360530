"""The two rope models side by side in the dual-arm task: speed and stretch of a gripper sweep.

    python scripts/experiments/compare_rope_models.py

Both ropes: the dual-arm task's (0.8 m, 25 points, 0.2 kg), hanging from two mocap grippers that
sweep back and forth for 5 s; the old flexcomp with its old settings, the chain with the shipped
ones. Prints physics steps/s (CPU time of this process) and the max edge stretch (every 25 steps).
The physics probes that chose the chain: `rope-planning check physics --probes`, docs/physics.md.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from rope_planning.scenes import generate_scene
from rope_planning.sim import RopeEnv
from rope_planning.scenes.physics_probes import flexcomp_sim
from rope_planning.tasks import make_task


def sweep(env: RopeEnv, seconds: float = 5.0) -> tuple[float, float]:
    """(steps/s, max relative edge stretch) of a 5 s two-gripper sweep."""
    m, d = env.model, env.data
    base = d.mocap_pos.copy()
    steps = int(seconds / m.opt.timestep)
    stretch = 0.0
    t0 = time.process_time()
    for k in range(steps):
        t = k * m.opt.timestep
        d.mocap_pos[:] = base + np.array([0.0, 0.15 * np.sin(2 * t), 0.0])
        d.mocap_pos[1, 0] = base[1, 0] - 0.25 * (1 - np.cos(t))
        mujoco.mj_step(m, d)
        if k % 25 == 0:
            e = np.linalg.norm(np.diff(env.rope.sim_points(d), axis=0), axis=1) / env.rope.seg
            stretch = max(stretch, float(np.abs(e - 1).max()))
    return steps / (time.process_time() - t0), stretch


def main() -> None:
    task = make_task("dual")
    for label, sim in (("flexcomp (old)", flexcomp_sim(task)), ("chain (shipped)", task.sim)):
        task.sim = sim
        env = RopeEnv(task, generate_scene(task, "free", 0))
        rate, stretch = sweep(env)
        print(f"{label:16s} {rate:8.0f} steps/s   max edge stretch {stretch:.4f}")


if __name__ == "__main__":
    main()
