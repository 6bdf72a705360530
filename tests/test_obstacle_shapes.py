"""Composite obstacle shapes (geometry/obstacle_shapes.py): every consumer covers every kind, the
task generators make every kind, and a U-pocket stops a rope dragged into it."""

import base64
import json
import re
from collections import Counter

import mujoco
import numpy as np
import pytest
import umsgpack

from rope_planning.geometry.collision import CollisionWorld
from rope_planning.geometry.meshes import obstacle_mesh, primitive_mesh
from rope_planning.geometry.obstacle_shapes import SHAPES
from rope_planning.geometry.obstacles import KINDS, Obstacle
from rope_planning.geometry.sdf import scene_sdf
from rope_planning.scenes import Scene, generate_scene
from rope_planning.sim.mjcf_builder import build_mjcf
from rope_planning.sim.rope_env import RopeEnv
from rope_planning.tasks import make_task
from rope_planning.tasks.clutter import SPACE_MIX, TABLE_MIX, bounds, overlaps, space_obstacle, table_obstacle
from rope_planning.viz import scene_html

CLEARANCE_MAP_WORD = 62  # primitives in one bitmask word of planning/clearance_map.py: its one-word fast path


def example(kind: str, seed: int = 0) -> tuple[str, Obstacle]:
    """(task name, a sampled `kind` obstacle) from the task whose generator makes that kind."""
    rng = np.random.default_rng(seed)
    if kind in TABLE_MIX:
        return "dragging", table_obstacle(kind, rng, 0.3, -0.2, kind)
    return "dual", space_obstacle(kind, rng, 0.8, 0.1, kind)


def test_every_kind_is_made_by_a_generator():
    assert set(KINDS) == set(TABLE_MIX) | set(SPACE_MIX)
    assert set(SHAPES) <= set(KINDS)


@pytest.mark.parametrize("kind", KINDS)
def test_mjcf_compiles_with_one_geom_per_primitive(kind):
    name, obstacle = example(kind)
    task = make_task(name)
    model = mujoco.MjModel.from_xml_string(build_mjcf(task, [obstacle]))
    geoms = [model.geom(i) for i in range(model.ngeom) if model.geom(i).name.startswith("obstacle_")]
    prims = obstacle.primitives()
    assert len(geoms) == len(prims) > 0
    for geom, prim in zip(geoms, prims):
        np.testing.assert_allclose(geom.pos, prim.pos, atol=1e-5)


@pytest.mark.parametrize("kind", KINDS)
def test_fcl_and_sdf_agree(kind):
    _, obstacle = example(kind)
    world = CollisionWorld([obstacle])
    box = bounds(obstacle)
    pts = np.random.default_rng(1).uniform(box[0] - 0.02, box[1] + 0.02, (3000, 3))
    sdf = scene_sdf(pts, [obstacle], max_distance=10.0)
    inside, outside = sdf < -0.002, sdf > 0.002
    assert inside.sum() >= 20 and outside.sum() >= 1000
    hit = world.spheres_in_collision(pts, 0.0)
    assert hit[inside].all() and not hit[outside].any()
    np.testing.assert_allclose(world.distances(pts[outside]), sdf[outside], atol=5e-3)
    centres = np.array([p.pos for p in obstacle.primitives()])
    assert (scene_sdf(centres, [obstacle]) < 0).all() and world.spheres_in_collision(centres, 0.0).all()
    above = np.array([[*centres[np.argmax(centres[:, 2])][:2], box[1, 2] + 0.003]])  # just over the top
    assert scene_sdf(above, [obstacle])[0] > 0 and not world.spheres_in_collision(above, 0.0)[0]


@pytest.mark.parametrize("kind", KINDS)
def test_mesh_is_the_union_of_watertight_parts(kind):
    _, obstacle = example(kind)
    mesh = obstacle_mesh(obstacle)
    assert mesh.is_watertight
    np.testing.assert_array_less(scene_sdf(mesh.vertices, [obstacle]), 1e-6)  # on or inside the shape
    for prim in obstacle.primitives():
        part = primitive_mesh(prim)
        assert part.is_watertight and part.is_convex
        np.testing.assert_allclose(part.center_mass, prim.pos, atol=1e-6)  # a convex part holds its centre
    assert np.isclose(mesh.volume, sum(primitive_mesh(p).volume for p in obstacle.primitives()))


def page_commands(html: str) -> list[dict]:
    blobs = json.loads(re.search(r"var commands = (\[.*?\]);", html, re.S).group(1))
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


@pytest.mark.parametrize("kind", KINDS)
def test_meshcat_draws_every_primitive(kind, monkeypatch):
    import meshcat.visualizer

    monkeypatch.setattr(meshcat.visualizer, "start_zmq_server_as_subprocess",
                        lambda *a, **k: pytest.fail("a meshcat server was started"))
    name, obstacle = example(kind)
    task = make_task(name)
    scene = generate_scene(task, "free", 0)
    scene = Scene(task.name, [obstacle], scene.start, scene.goal, kind="cluttered", task_config=task.config())
    cmds = page_commands(scene_html(task, scene))
    drawn = {c["path"]: np.array(c["matrix"]).reshape(4, 4).T for c in cmds
             if c["type"] == "set_transform" and f"/obstacles/{kind}/" in c["path"]}
    prims = obstacle.primitives()
    assert len(drawn) == len(prims)
    for j, prim in enumerate(prims):
        path = next(p for p in drawn if p.endswith(f"/obstacles/{kind}/{j}"))
        np.testing.assert_allclose(drawn[path][:3, 3], prim.pos, atol=1e-6)


@pytest.mark.parametrize("kind", sorted(SHAPES))
def test_scene_json_round_trip_and_size_checks(kind):
    _, obstacle = example(kind)
    again = Obstacle.from_dict(json.loads(json.dumps(obstacle.to_dict())))
    assert again.kind == kind and np.allclose(again.size, obstacle.size)
    for a, b in zip(again.primitives(), obstacle.primitives()):
        assert a.kind == b.kind and np.allclose(a.pos, b.pos) and np.isclose(a.yaw, b.yaw)
    with pytest.raises(ValueError, match="size needs"):
        Obstacle(kind, obstacle.pos, obstacle.size[:-1])
    with pytest.raises(ValueError, match="positive"):
        Obstacle(kind, obstacle.pos, [-v for v in obstacle.size])


@pytest.mark.parametrize("kind, size, message", [
    ("ring", [0.01, 0.008, 0.7, 0.01], "no hole"),
    ("ring_vertical", [0.1, 0.1, 0.01, 0.1, 0.01], "loop_centre_height"),
    ("overhang", [0.1, 0.005, 0.05, 0.01, 0.015], "shelf_half_depth"),
    ("flat_hook", [0.05, 0.03, 0.08, 0.008, 0.03], "tip_half_length"),
    ("bar", [0.01, 0.7, 0.01, 0.015], "half_span"),
])
def test_inconsistent_sizes_are_refused(kind, size, message):
    with pytest.raises(ValueError, match=message):
        Obstacle(kind, [0.0, 0.0, 0.0], size)


@pytest.mark.parametrize("name, mix", [("dragging", TABLE_MIX), ("dual", SPACE_MIX)])
def test_sampler_makes_every_kind_apart_and_within_one_clearance_word(name, mix):
    task = make_task(name)
    counts: Counter = Counter()
    worst = 0
    for seed in range(300):
        obstacles = task.sample_obstacles(np.random.default_rng(seed))
        counts.update(o.kind for o in obstacles)
        boxes = [bounds(o) for o in obstacles]
        assert not any(overlaps(a, b, 0.0) for i, a in enumerate(boxes) for b in boxes[i + 1:])
        worst = max(worst, max(len(o.primitives()) for o in obstacles))
    assert set(counts) == set(mix)
    # a blocked scene holds up to n_obstacles + 1 of them
    assert worst * (task.options.n_obstacles + 1) <= CLEARANCE_MAP_WORD


@pytest.mark.parametrize("name, mix", [("dragging", TABLE_MIX), ("dual", SPACE_MIX)])
def test_training_and_test_scenes_hold_the_new_kinds(name, mix):
    task = make_task(name)
    cluttered = Counter(o.kind for s in range(60) for o in generate_scene(task, "cluttered", s).obstacles)
    assert set(cluttered) == set(mix)
    blocked = Counter(o.kind for s in range(8) for o in generate_scene(task, "blocked", s).obstacles)
    assert set(blocked) & set(SHAPES)


def pocket_pull(obstacles: list[Obstacle]) -> np.ndarray:
    """Drag a straight rope (trailing -y behind the gripper at (0, -0.1)) 0.19 m along +y into the
    pocket's mouth, then 0.3 m sideways along +x; the final rope points [N, 3]."""
    task = make_task("dragging")
    n, r = task.n_points, task.rope.radius
    rope = np.stack([np.zeros(n), np.linspace(-0.1, -0.6, n), np.full(n, r)], 1)
    start = task.pack(rope[:1].copy(), rope)
    env = RopeEnv(task, Scene("dragging", obstacles, start, np.array([0.0, 0.4, r]), kind="cluttered"))
    env.reset()
    for action in [(0.0, 0.1), (0.0, 0.09), (0.15, 0.0), (0.15, 0.0)]:
        state, *_ = env.step(np.array(action))
    return task.rope_points(state)


def test_u_pocket_stops_a_rope_dragged_into_it():
    """The gripper (which has no collider: a hand lifting over the walls) leaves through the side
    wall; the rope cannot. A lone back wall lets the rope slide away along it."""
    w, d = 0.06, 0.07  # inner half-width and half-depth: the mouth faces -y, interior y in [0, 0.14]
    pocket = Obstacle("pocket", [0.0, d, 0.0], [w, d, 0.04, 0.01], yaw=-np.pi / 2)
    back = pocket.primitives()[0]
    wall = Obstacle("box", list(back.pos), list(back.size), back.yaw)
    gripper_end = np.array([0.3, 0.09])  # inside the pocket's depth, 0.24 m past its side wall
    held = pocket_pull([pocket])
    assert held[:, 0].max() < w and held[:, 1].max() < 2 * d  # no point past the side or the back wall
    assert np.linalg.norm(held[0, :2] - gripper_end) > 0.2  # the held end stayed behind
    assert scene_sdf(held, [pocket]).min() > -0.005  # stopped, not tunnelled
    slid = pocket_pull([wall])
    assert np.linalg.norm(slid[0, :2] - gripper_end) < 0.03  # without the side walls the rope follows
