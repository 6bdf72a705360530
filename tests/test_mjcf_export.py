"""`scene --mjcf` / `export_mjcf`: the exported model opens at the scene's start (qpos0), with a
floor, a goal marker that collides with nothing, and a camera."""

import mujoco
import numpy as np
import pytest

from rope_planning.scenes import generate_scene
from rope_planning.sim.mjcf_builder import build_mjcf, export_mjcf
from rope_planning.sim.rope_model import RopeHandle
from rope_planning.tasks import make_task


def _held_sites(task):
    return [("gripper_site", "rope_start")] if task.n_grippers == 1 else \
        [("gripper_left_site", "rope_start"), ("gripper_right_site", "rope_end")]


@pytest.mark.parametrize("name,seed", [("dragging", 0), ("dragging", 3), ("dual", 0), ("dual", 2)])
def test_export_opens_at_the_start(name, seed):
    task = make_task(name)
    scene = generate_scene(task, "cluttered", seed)
    model = mujoco.MjModel.from_xml_string(export_mjcf(task, scene.obstacles, scene.start, scene.goal))
    data = mujoco.MjData(model)  # qpos0, nothing else set
    mujoco.mj_forward(model, data)
    points = RopeHandle(model, task.rope, task.sim).points(data)
    assert np.abs(points - task.rope_points(scene.start)).max() < 1e-6
    # grippers at their start; each grasp holds as well as the scene's own start state does
    held = task.rope_points(scene.start)[[0, -1][:task.n_grippers]]
    gaps = np.linalg.norm(task.grippers(scene.start) - held, axis=1)
    for (site1, site2), gap in zip(_held_sites(task), gaps):
        violation = np.linalg.norm(data.site_xpos[model.site(site1).id] - data.site_xpos[model.site(site2).id])
        assert violation == pytest.approx(gap, abs=1e-5) and violation < 2e-3
    # keyframe 'start' is the same state
    assert np.abs(model.key("start").qpos - model.qpos0).max() < 1e-5
    goal = model.geom("goal")
    assert model.geom_contype[goal.id] == 0 and model.geom_conaffinity[goal.id] == 0
    assert np.allclose(model.geom_pos[goal.id], scene.goal, atol=1e-6)
    assert np.allclose(model.site_pos[model.site("goal").id], scene.goal, atol=1e-6)
    assert model.ncam == 1 and model.camera("overview")
    floor_name = "floor" if task.floor_height() is not None else "ground"
    floor = model.geom(floor_name)
    assert model.geom_type[floor.id] == mujoco.mjtGeom.mjGEOM_PLANE
    if task.floor_height() is None:  # dual-arm: a visual ground only
        assert model.geom_contype[floor.id] == 0 and model.geom_conaffinity[floor.id] == 0
    else:
        assert model.geom_pos[floor.id][2] == pytest.approx(task.floor_height())
        assert model.geom_size[floor.id][:2] == pytest.approx([task.table_half_size] * 2)  # the task's table


def test_goal_marker_changes_no_step():
    """The same steps with and without the visual additions give the same rope (they touch nothing)."""
    task = make_task("dual")
    scene = generate_scene(task, "cluttered", 1)
    text = export_mjcf(task, scene.obstacles, scene.start, scene.goal)
    stripped = "\n".join(line for line in text.splitlines()
                         if not any(k in line for k in ('name="goal"', 'name="ground"', "<camera", "<statistic")))
    runs = []
    for xml in (text, stripped):
        model = mujoco.MjModel.from_xml_string(xml)
        data = mujoco.MjData(model)
        for _ in range(100):
            mujoco.mj_step(model, data)
        runs.append(data.qpos.copy())
    assert np.array_equal(runs[0], runs[1])


def test_simulator_model_still_built_straight():
    """The simulator's own model (build_mjcf) keeps the straight rest rope: the export changes nothing there."""
    task = make_task("dragging")
    model = mujoco.MjModel.from_xml_string(build_mjcf(task, [], generate_scene(task, "free", 0).start))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    pts = RopeHandle(model, task.rope, task.sim).points(data)
    assert np.allclose(pts[:, 1:], 0.0) and np.allclose(pts[:, 0], np.linspace(0, task.rope.length, task.n_points))
