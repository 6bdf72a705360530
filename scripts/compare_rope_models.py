"""Why the rope is a 1-D flexcomp: speed and stretch against a chain of capsule bodies.

    python scripts/compare_rope_models.py

Both ropes: 0.8 m, 25 points, 0.2 kg, hanging from two mocap grippers that sweep back and forth for
5 s at 4 ms. Prints steps/s and the max edge stretch for each; docs/physics.md records the result.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from rope_planning.scenes import generate_scene
from rope_planning.sim import RopeEnv
from rope_planning.tasks import make_task

N, LENGTH, MASS = 25, 0.8, 0.2


def chain_xml(dt: float) -> str:
    seg = LENGTH / (N - 1)
    body = ""
    for i in range(N - 1):
        joint = '<joint type="ball" damping="0.001"/>' if i else "<freejoint/>"
        body += (f'<body name="b{i}" pos="{seg if i else 0} 0 0">{joint}'
                 f'<geom type="capsule" fromto="0 0 0 {seg} 0 0" size="0.01" mass="{MASS / (N - 1)}"/>')
    body += "</body>" * (N - 1)
    return f"""<mujoco><option timestep="{dt}" integrator="implicitfast"/>
    <worldbody><body name="gl" mocap="true"/><body name="gr" mocap="true" pos="{LENGTH} 0 0"/>
    {body}</worldbody>
    <equality><connect body1="gl" body2="b0" anchor="0 0 0"/>
    <connect body1="gr" body2="b{N - 2}" anchor="0 0 0" /></equality></mujoco>"""


def sweep(m: mujoco.MjModel, d: mujoco.MjData, points, seconds: float = 5.0) -> tuple[float, float]:
    base = d.mocap_pos.copy()
    steps = int(seconds / m.opt.timestep)
    stretch = 0.0
    t0 = time.perf_counter()
    for k in range(steps):
        d.mocap_pos[:] = base + np.array([0.0, 0.15 * np.sin(k * m.opt.timestep * 2), 0.0])
        d.mocap_pos[1, 0] = base[1, 0] - 0.25 * (1 - np.cos(k * m.opt.timestep))
        mujoco.mj_step(m, d)
        if k % 25 == 0:
            e = np.linalg.norm(np.diff(points(), axis=0), axis=1) / (LENGTH / (N - 1))
            stretch = max(stretch, float(np.abs(e - 1).max()))
    return steps / (time.perf_counter() - t0), stretch


def main() -> None:
    task = make_task("dual")
    env = RopeEnv(task, generate_scene(task, "free", 0))
    rate, stretch = sweep(env.model, env.data, lambda: env.data.flexvert_xpos)
    print(f"flexcomp (rope_planning):  {rate:8.0f} steps/s   max edge stretch {stretch:.4f}")
    m = mujoco.MjModel.from_xml_string(chain_xml(task.sim.timestep))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    ids = [m.body(f"b{i}").id for i in range(N - 1)]

    def chain_points():
        tip = d.xpos[ids[-1]] + d.xmat[ids[-1]].reshape(3, 3)[:, 0] * LENGTH / (N - 1)
        return np.vstack([d.xpos[ids], tip])

    rate, stretch = sweep(m, d, chain_points)
    print(f"capsule chain (ball joints): {rate:6.0f} steps/s   max edge stretch {stretch:.4f}")


if __name__ == "__main__":
    main()
