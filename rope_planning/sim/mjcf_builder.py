"""Build the MuJoCo model (MJCF text) of a task with a scene's obstacles.

The rope is a 1-D `flexcomp` in the worldbody (one slide-jointed body per point); each gripper is
a mocap body welded to its rope end by a `connect` equality. See docs/physics.md for why.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

import numpy as np

from rope_planning.geometry.obstacles import Obstacle, all_primitives
from rope_planning.tasks.base import Task

GRIPPER_BODIES = ("gripper_left", "gripper_right")


def _vec(v) -> str:
    return " ".join(f"{float(x):.6g}" for x in np.ravel(v))


def _gripper_names(task: Task) -> tuple[str, ...]:
    return ("gripper",) if task.n_grippers == 1 else GRIPPER_BODIES


def held_points(task: Task) -> list[int]:
    """Rope point index held by each gripper."""
    return [0] if task.n_grippers == 1 else [0, task.n_points - 1]


def build_mjcf(task: Task, obstacles: list[Obstacle], start_state: np.ndarray | None = None,
               model_name: str = "rope_scene") -> str:
    """MJCF text of `task` among `obstacles`; with `start_state` [S] a keyframe 'start' is added."""
    rope, sim = task.rope, task.sim
    if start_state is None:
        start_state = np.zeros(task.state_dim)
    grippers = task.grippers(np.asarray(start_state))
    names = _gripper_names(task)
    lines = [
        f'<mujoco model={quoteattr(model_name)}>',
        '  <compiler autolimits="true"/>',
        f'  <option timestep="{sim.timestep}" integrator="{sim.integrator}" iterations="{sim.iterations}"'
        ' cone="pyramidal"/>',
        '  <size memory="20M"/>',
        '  <visual><global offwidth="1280" offheight="960"/></visual>',
        '  <default><geom rgba="0.55 0.55 0.6 1"/></default>',
        '  <worldbody>',
        '    <light pos="0 0 3" dir="0 0 -1" directional="true"/>',
    ]
    floor = task.floor_height()
    if floor is not None:
        half = task.options.get("table_half_size", 2.0)
        lines.append(f'    <geom name="floor" type="plane" pos="0 0 {floor}" size="{half} {half} 0.05"'
                     f' friction="{rope.friction} 0.005 0.0001" rgba="0.8 0.75 0.65 1"/>')
    for i, prim in enumerate(all_primitives(obstacles)):
        quat = [np.cos(prim.yaw / 2), 0.0, 0.0, np.sin(prim.yaw / 2)]
        lines.append(f'    <geom name="obstacle_{i}" type="{prim.kind}" pos="{_vec(prim.pos)}" '
                     f'size="{_vec(prim.size)}" quat="{_vec(quat)}" friction="{rope.friction} 0.005 0.0001"'
                     ' rgba="0.35 0.45 0.75 1"/>')
    # A `connect` fixes the body2 anchor at compile time (qpos0), so the grippers are defined at their
    # held points' rest positions; the keyframe (or RopeEnv.set_state) moves them to the start.
    rest = _rest_positions(task)
    for name, idx in zip(names, held_points(task)):
        lines.append(f'    <body name="{name}" mocap="true" pos="{_vec(rest[idx])}">'
                     f'<geom type="sphere" size="{1.5 * rope.radius:.4g}" contype="0" conaffinity="0"'
                     ' rgba="0.9 0.3 0.2 1"/></body>')
    spacing = rope.spacing
    lines += [
        f'    <flexcomp name="rope" type="grid" dim="1" count="{rope.n_points} 1 1"'
        f' spacing="{spacing:.6g} 1 1" pos="{spacing * (rope.n_points - 1) / 2:.6g} 0 0"'
        f' radius="{rope.radius}" mass="{rope.mass}" rgba="0.95 0.75 0.2 1">',
        f'      <edge equality="true" damping="{rope.damping}" solref="{_vec(sim.edge_solref)}"'
        f' solimp="{_vec(sim.edge_solimp)}"/>',
        f'      <contact condim="3" friction="{rope.friction} 0.005 0.0001" selfcollide="none"'
        ' solref="0.005 1" solimp="0.95 0.99 0.001"/>',
        '    </flexcomp>',
        '  </worldbody>',
        '  <equality>',
    ]
    for name, idx in zip(names, held_points(task)):
        lines.append(f'    <connect body1="{name}" body2="rope_{idx}" anchor="0 0 0"'
                     f' solref="{_vec(sim.equality_solref)}"/>')
    lines.append('  </equality>')
    if start_state is not None and np.any(start_state):
        qpos = task.rope_points(np.asarray(start_state)) - _rest_positions(task)
        lines += ['  <keyframe>',
                  f'    <key name="start" qpos="{_vec(qpos)}" mpos="{_vec(grippers)}"/>',
                  '  </keyframe>']
    lines.append('</mujoco>')
    return "\n".join(lines) + "\n"


def _rest_positions(task: Task) -> np.ndarray:
    """[N, 3] world positions of the rope bodies at qpos = 0 (the straight rope along +x from 0)."""
    pts = np.zeros((task.n_points, 3))
    pts[:, 0] = np.arange(task.n_points) * task.rope.spacing
    return pts
