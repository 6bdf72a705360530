"""Physics quality of the rope simulation over random valid actions: NaN, stretch, penetration, speed.

Random valid actions (repeat probability 0.7) in cluttered scenes, a fresh scene every `per_scene`
actions (scene seeds seed * 10000 + k); a scene ends early at a NaN or when a grasp drops the rope
(counted in `nan` / `dropped`; the dropping action's stretch counts, its end state does not). Stretch
and contact depth are maxima over every physics step inside each action (RopeEnv's per-step checks);
`stretch_end_max` is the end-of-action figure alone. `rope-planning check physics` prints these
figures; docs/physics.md records them. Lengths in m, speeds in m/s.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from rope_planning.scenes.scene_generator import generate_scene
from rope_planning.sim.rope_env import RopeEnv
from rope_planning.tasks import SimConfig, make_task
from rope_planning.tasks.base import Task
from rope_planning.tasks.feasibility import sample_valid_action

COUNTS = ("actions", "nan", "unstable", "mujoco_warnings", "dropped", "stretch_over_5pct", "stretch_over_15pct")
_PER_STEP = ("stretch", "stretch_end", "contact_depth", "gripper_depth", "where")
_SETTLED = ("length", "penetration", "speed", "weld_error")


@dataclasses.dataclass
class _Samples:
    """Per-action figures of one `measure` run, and its counts."""

    lists: dict[str, list[float]] = dataclasses.field(
        default_factory=lambda: {k: [] for k in _PER_STEP + _SETTLED})
    nan: int = 0
    unstable: int = 0
    warned: int = 0
    dropped: int = 0
    sim_time: float = 0.0

    def add(self, task: Task, state: np.ndarray, info: dict, scene_seed: int) -> None:
        """One action's figures; those of the settled state only when the grasp still holds."""
        for key in ("stretch", "stretch_end", "contact_depth", "gripper_depth"):
            self.lists[key].append(info[key])
        self.lists["where"].append(scene_seed)
        self.unstable += not info["stable"]
        if info.get("dropped"):
            self.dropped += 1
            return
        self.warned += bool(info["warnings"])
        rope = task.rope_points(state)
        self.lists["length"].append(np.linalg.norm(np.diff(rope, axis=0), axis=1).sum() / task.rope.length - 1.0)
        for key in ("penetration", "speed", "weld_error"):
            self.lists[key].append(info[key])


def _run_scene(task: Task, samples: _Samples, scene_seed: int, n: int, rng: np.random.Generator) -> None:
    """`n` random valid actions in the cluttered scene of `scene_seed`, until a NaN or a drop."""
    scene = generate_scene(task, "cluttered", seed=scene_seed)
    env = RopeEnv(task, scene, measure_penetration=True)
    state, _ = env.reset()
    world = scene.collision_world()
    action = None
    for _ in range(n):
        action = sample_valid_action(task, state, rng, world, action, repeat_prob=0.7)
        t0 = time.perf_counter()
        state, _, _, _, info = env.step(action)
        samples.sim_time += time.perf_counter() - t0
        if not np.isfinite(state).all():
            samples.nan += 1
            return
        samples.add(task, state, info, scene.seed)
        if info.get("dropped"):  # the grasp let go (sim/grasp.py): the rest of this scene is a falling rope
            return


def measure(task_name: str, sim: SimConfig, n_actions: int, seed: int = 0, per_scene: int = 20) -> dict:
    """Figures of `n_actions` random valid actions of task `task_name` under `sim` (one JSON-able dict)."""
    task = make_task(task_name, sim=sim)
    rng = np.random.default_rng(seed)
    samples = _Samples()
    for k in range(0, n_actions, per_scene):
        _run_scene(task, samples, seed * 10_000 + k, min(per_scene, n_actions - k), rng)
    v = samples.lists
    s, p = np.array(v["stretch"]), np.array(v["penetration"])
    return {
        "task": task_name, "seed": seed, "timestep": sim.timestep, "equality_solref": list(sim.equality_solref),
        "iterations": sim.iterations, "actions": n_actions, "nan": samples.nan, "unstable": samples.unstable,
        "mujoco_warnings": samples.warned, "dropped": samples.dropped,
        "stretch_over_5pct": int(np.sum(s > 0.05)), "stretch_over_15pct": int(np.sum(s > 0.15)),
        "stretch_max": float(s.max()), "stretch_max_scene_seed": int(v["where"][int(s.argmax())]),
        "stretch_end_max": float(np.max(v["stretch_end"])), "stretch_p99": float(np.quantile(s, 0.99)),
        "contact_depth_max_m": float(np.max(v["contact_depth"])),
        "gripper_depth_max_m": float(np.max(v["gripper_depth"])),
        "stretch_mean": float(s.mean()), "length_stretch_max": float(np.max(np.abs(v["length"]))),
        "penetration_max_m": float(p.max()),
        "rope_radius_m": task.rope.radius, "speed_max": float(np.max(v["speed"])),
        "weld_error_max_m": float(np.max(v["weld_error"])),
        "actions_per_s": n_actions / samples.sim_time,
    }


def sweep_settings(sim: SimConfig) -> list[SimConfig]:
    """The timestep x gripper-weld solref grid around `sim` (`--sweep`)."""
    return [dataclasses.replace(sim, timestep=dt, equality_solref=ref)
            for dt in (0.002, 0.004, 0.008) for ref in ((0.004, 1.0), (0.01, 1.0), (0.02, 1.0))]


def worst(runs: list[dict]) -> dict:
    """One line over several seeds: counts summed, `*_max` maxima (with the seed that gave them)."""
    out = {"task": runs[0]["task"], "seeds": [r["seed"] for r in runs], "worst_over_seeds": True,
           "timestep": runs[0]["timestep"]}
    for key in COUNTS:
        out[key] = sum(r[key] for r in runs)
    for key in [k for k in runs[0] if k.endswith("_max") or k.endswith("_max_m") or k == "stretch_p99"]:
        top = max(runs, key=lambda r: r[key])
        out[key], out[f"{key}_seed"] = top[key], top["seed"]
    out["stretch_max_scene_seed"] = max(runs, key=lambda r: r["stretch_max"])["stretch_max_scene_seed"]
    out["actions_per_s"] = float(np.mean([r["actions_per_s"] for r in runs]))
    return out
