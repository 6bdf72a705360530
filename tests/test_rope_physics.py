"""Rope physics probes (fast versions) and the rope state interface of both rope models.

Thresholds are 2-3x looser than measured (docs/physics.md, `rope-planning check physics --probes`).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from rope_planning.scenes import generate_scene
from rope_planning.sim import RopeEnv
from rope_planning.scenes import physics_probes as pp
from rope_planning.tasks import make_task, task_names


def test_chain_is_inextensible_when_caught_and_pulled():
    task = make_task("dual")
    r = pp.caught_stretch(task.rope, task.sim, pull=20.0, seconds=0.6)
    assert r["stable"]
    assert r["length_stretch"] <= 0.01  # measured 0 (rigid links); the flexcomp: 81 %
    assert r["grasp_gap_m"] <= 0.02  # measured 5.6 mm


def test_flexcomp_stretches_where_the_chain_does_not():
    task = make_task("dual")
    r = pp.caught_stretch(task.rope, pp.flexcomp_sim(task), pull=20.0, seconds=0.6)
    assert r["length_stretch"] > 0.2  # the old rope: 81 % at 20 N


@pytest.mark.parametrize("obstacle", ["bar", "posts"])
def test_dragging_rope_does_not_tunnel_at_50_n(obstacle):
    task = make_task("dragging")
    r = pp.tunnelling(task.rope, task.sim, obstacle, pull=50.0, seconds=0.6)
    assert r["stable"] and not r["passed"]
    assert r["max_penetration_m"] < task.rope.radius + 0.01  # measured 12.6 / 7.3 mm; through: 25 mm


def test_capstan_ratio_grows_with_friction():
    task = make_task("dragging")
    low, high = (pp.capstan(task.rope, task.sim, mu, pull_time=2.0) for mu in (0.3, 1.0))
    assert low["sliding"] and high["sliding"] and low["stable"] and high["stable"]
    assert low["ratio"] > 1.2  # measured 1.5
    assert high["ratio"] > 1.5 * low["ratio"]  # measured 4.0 vs 1.5


def test_bending_stiffness_holds_a_cantilever_up():
    task = make_task("dual")
    stiff = pp.cantilever(task.rope, task.sim, seconds=2.0)["sag_m"]
    free = pp.cantilever(task.rope, dataclasses.replace(task.sim, bend_stiffness=0.0), seconds=2.0)["sag_m"]
    assert free > 0.28  # free links hang straight down
    assert stiff < free - 0.025  # measured 0.25 vs 0.30


@pytest.mark.parametrize("model", ["chain", "flexcomp"])
@pytest.mark.parametrize("name", task_names())
def test_set_state_get_state_round_trip(name, model):
    task = make_task(name)
    task.sim = dataclasses.replace(task.sim, rope_model=model)
    scene = generate_scene(task, "free", seed=3)
    env = RopeEnv(task, scene)
    state, _ = env.reset()
    rope = task.rope_points(state)
    np.testing.assert_allclose(rope[0], task.rope_points(scene.start)[0], atol=1e-9)
    assert np.abs(state - scene.start).max() < 0.01  # the chain projects onto fixed link lengths
    env.set_state(state)
    np.testing.assert_allclose(env.get_state(), state, atol=1e-6)
    moved = state.copy()
    moved[:] += 0.05
    env.set_state(moved)
    np.testing.assert_allclose(env.get_state(), moved, atol=1e-6)


@pytest.mark.parametrize("name", task_names())
def test_chain_set_state_projects_onto_link_lengths(name):
    task = make_task(name)
    task.sim = dataclasses.replace(task.sim, links_per_segment=2)
    env = RopeEnv(task, generate_scene(task, "free", seed=1))
    state = env.get_state()
    bent = state.copy()
    pts = task.rope_points(bent)
    pts[1:] += np.random.default_rng(0).normal(0.0, 0.01, pts[1:].shape)  # lengths now off
    env.set_state(task.pack(task.grippers(bent), pts))
    sim_pts = env.rope.sim_points(env.data)
    np.testing.assert_allclose(np.linalg.norm(np.diff(sim_pts, axis=0), axis=1), env.rope.seg, atol=1e-6)
    np.testing.assert_allclose(sim_pts[0], pts[0], atol=1e-9)


@pytest.mark.parametrize("name", task_names())
def test_mjcf_export_opens_with_named_grasps(name):
    task = make_task(name)
    env = RopeEnv(task, generate_scene(task, "cluttered", seed=0))
    state = env.get_state()
    model = mujoco.MjModel.from_xml_string(env.mjcf())
    grippers = ["gripper"] if task.n_grippers == 1 else ["gripper_left", "gripper_right"]
    for g in grippers:
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"grasp_{g}") >= 0
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("start").id)
    mujoco.mj_forward(model, data)
    from rope_planning.sim.rope_model import RopeHandle
    np.testing.assert_allclose(RopeHandle(model, task.rope, task.sim).points(data), task.rope_points(state),
                               atol=1e-5)
