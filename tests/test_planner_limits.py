"""The planner has no obstacle-count cap below the scene's own (1,000 obstacles): the clearance map's
per-cell bitmask takes any number of primitives, in words of 62, and still agrees with python-fcl."""

import json

import numpy as np
import pytest

from rope_planning.cli import plan_cmd
from rope_planning.cli.main import main
from rope_planning.geometry.collision import CollisionWorld
from rope_planning.geometry.obstacles import Obstacle, all_primitives
from rope_planning.planning.clearance_map import WORD_BITS, ClearanceMap
from rope_planning.planning.kinematic_models import kinematic_models
from rope_planning.scenes import Scene, generate_scene
from rope_planning.tasks import make_task
from rope_planning.tasks.feasibility import action_valid


def small_boxes(task, n: int, keep_clear: np.ndarray, seed: int = 0, z: float | None = None) -> list[Obstacle]:
    """`n` small boxes (1.6 x 1.6 cm) in the workspace, at least 8 cm (in x, y) from `keep_clear` [P, 3]."""
    rng = np.random.default_rng(seed)
    lo, hi = task.workspace
    out: list[Obstacle] = []
    while len(out) < n:
        p = rng.uniform(lo, hi)
        if z is not None:
            p[2] = z
        if np.min(np.linalg.norm(keep_clear[:, :2] - p[:2], axis=1)) >= 0.08:
            out.append(Obstacle("box", p.tolist(), [0.008, 0.008, 0.01], float(rng.uniform(0, 3)), name=f"b{len(out)}"))
    return out


def _agrees_with_fcl(task, obstacles, rng, n_states=40):
    cmap = ClearanceMap(task, obstacles)
    assert len(cmap.primitives) > WORD_BITS and len(cmap.words) == -(-len(cmap.primitives) // WORD_BITS)
    world = CollisionWorld(obstacles)
    start = generate_scene(task, "free", 0).start
    lo, hi = task.workspace
    checked = valid = 0
    for _ in range(n_states):
        state = start.copy()
        state[: 3 * task.n_grippers] = rng.uniform(lo, hi, (task.n_grippers, 3)).ravel()
        actions = np.stack([task.sample_action(rng) for _ in range(8)])
        expect = [action_valid(task, state, a, world) for a in actions]
        assert cmap.actions_valid(state, actions).tolist() == expect
        checked += len(expect)
        valid += sum(expect)
    return checked, valid


def test_clearance_map_past_62_primitives_matches_fcl():
    task = make_task("dragging")
    obstacles = small_boxes(task, 150, np.zeros((1, 3)) + 5.0, z=0.01)  # dense: many moves touch a box
    checked, valid = _agrees_with_fcl(task, obstacles, np.random.default_rng(1))
    assert 0.1 * checked < valid < checked


def test_clearance_map_past_62_primitives_in_3d_matches_fcl():
    task = make_task("dual")  # a 3-D grid: each word spans only the box around its primitives
    rng = np.random.default_rng(2)
    lo, hi = task.workspace
    obstacles = [Obstacle("hook", rng.uniform(lo, hi).tolist(), [0.04, 0.06, 0.01], float(rng.uniform(0, 3)))
                 for _ in range(30)]  # 90 primitives
    assert len(all_primitives(obstacles)) == 90
    cmap = ClearanceMap(task, obstacles)
    assert any(bits.shape != tuple(cmap.shape) for _, _, bits in cmap.words)
    checked, valid = _agrees_with_fcl(task, obstacles, rng, n_states=25)
    assert 0 < valid < checked


@pytest.fixture()
def kinematic(monkeypatch):
    monkeypatch.setattr(plan_cmd, "load_models", lambda task, directory: kinematic_models(task))


def test_plan_runs_a_scene_of_70_obstacles(kinematic, tmp_path, capsys):
    task = make_task("dragging")
    free = generate_scene(task, "free", 1)
    keep = np.concatenate([task.rope_points(free.start), task.grippers(free.start), free.goal[None]])
    scene = Scene(task.name, small_boxes(task, 70, keep, z=0.01), free.start, free.goal, kind="cluttered",
                  task_config=free.task_config)
    path, record = tmp_path / "s70.json", tmp_path / "r.json"
    scene.save(path)
    assert len(all_primitives(Scene.load(path).obstacles)) == 70
    code = main(["plan", "--scene", str(path), "--method", "no-classifier", "--budget-clock", "extensions",
                 "--set", "attempt_extensions=300", "trial_extensions=600", "max_replans=1", "--quiet",
                 "--record", str(record)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "ClearanceMap" not in captured.err and "bug" not in captured.err
    assert json.loads(record.read_text())["method"] == "no-classifier"
