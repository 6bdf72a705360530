"""meshcat HTML export: self-contained pages holding the scene and the animation; the `view` command."""

import base64
import json
import re

import numpy as np
import pytest
import umsgpack

from rope_planning.cli.main import main
from rope_planning.data import CollectConfig, collect_dataset
from rope_planning.geometry.obstacles import Obstacle
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task
from rope_planning.viz import plan_html, scene_html
from rope_planning.viz.meshcat_scene import primitive_geometry, rope_poses


@pytest.fixture(autouse=True)
def _no_meshcat_server(monkeypatch):
    """The HTML export must not start meshcat's zmq server subprocess."""
    import meshcat.visualizer  # after rope_planning.viz, which silences meshcat's import-time warning

    def refuse(*args, **kwargs):
        raise AssertionError("a meshcat server was started")

    monkeypatch.setattr(meshcat.visualizer, "start_zmq_server_as_subprocess", refuse)


def page_commands(html: str) -> list[dict]:
    """The meshcat commands embedded in a page, decoded."""
    blobs = json.loads(re.search(r"var commands = (\[.*?\]);", html, re.S).group(1))
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def objects(commands: list[dict]) -> dict[str, dict]:
    return {c["path"]: c["object"] for c in commands if c["type"] == "set_object"}


def transforms(commands: list[dict]) -> dict[str, np.ndarray]:
    return {c["path"]: np.array(c["matrix"]).reshape(4, 4).T for c in commands if c["type"] == "set_transform"}


def fake_trajectory(task, scene, n: int, seed: int = 0) -> np.ndarray:
    """[n, S] states: the start state translated a little more each step (no simulation needed)."""
    step = np.random.default_rng(seed).normal(0.0, 0.02, 3)
    pts = task.rope_points(scene.start)[None] + np.arange(n)[:, None, None] * step
    grips = task.grippers(scene.start)[None] + np.arange(n)[:, None, None] * step
    return task.pack(grips, pts)


@pytest.mark.parametrize("name", ["dragging", "dual"])
def test_scene_page_is_self_contained_and_holds_the_scene(name):
    task = make_task(name)
    scene = generate_scene(task, "cluttered", 1)
    html = scene_html(task, scene)
    assert not re.search(r"<(script|link|img)[^>]*(src|href)\s*=", html), "page loads an external resource"
    assert "MeshCat.Viewer" in html and len(html) > 500_000  # meshcat's viewer JavaScript is inlined
    cmds = page_commands(html)
    objs, poses = objects(cmds), transforms(cmds)
    n_prims = sum(len(o.primitives()) for o in scene.obstacles)
    assert len([p for p in objs if p.startswith("/meshcat/world/obstacles/")]) == n_prims
    goal = objs["/meshcat/world/goal"]
    assert goal["geometries"][0]["radius"] == pytest.approx(task.goal_tolerance)
    np.testing.assert_allclose(poses["/meshcat/world/goal"][:3, 3], scene.goal)
    assert ("/meshcat/world/table" in objs) == (task.floor_height() is not None)
    if task.table_half_size is not None:  # the simulator's table (sim/mjcf_builder.py), not a size of its own
        table = objs["/meshcat/world/table"]["geometries"][0]
        assert [table["width"], table["height"]] == pytest.approx([2 * task.table_half_size] * 2)
    assert len([p for p in objs if p.startswith("/meshcat/rope/point_")]) == task.n_points
    assert len([p for p in objs if p.startswith("/meshcat/rope/link_")]) == task.n_points - 1
    for k, grip in enumerate(task.grippers(scene.start)):
        np.testing.assert_allclose(poses[f"/meshcat/grippers/gripper_{k}"][:3, 3], grip)
    assert not any(c["type"] == "set_animation" for c in cmds)


@pytest.mark.parametrize("name", ["dragging", "dual"])
def test_trajectory_page_animates_every_state(name):
    task = make_task(name)
    scene = generate_scene(task, "cluttered", 2)
    states = fake_trajectory(task, scene, 7)
    cmds = page_commands(scene_html(task, scene, states, fps=5.0))
    [anim] = [c for c in cmds if c["type"] == "set_animation"]
    assert anim["options"]["play"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    assert len(clips) == 2 * task.n_points - 1 + task.n_grippers
    clip = clips["/meshcat/grippers/gripper_0"]
    assert clip["fps"] == 5.0
    [position] = [t for t in clip["tracks"] if t["name"] == ".position"]
    assert [k["time"] for k in position["keys"]] == list(range(7))
    np.testing.assert_allclose([k["value"] for k in position["keys"]], task.grippers(states)[:, 0])
    tip = clips[f"/meshcat/rope/point_{task.n_points - 1:02d}"]
    [tip_pos] = [t for t in tip["tracks"] if t["name"] == ".position"]
    np.testing.assert_allclose(tip_pos["keys"][-1]["value"], task.rope_points(states[-1])[-1])


def test_plan_page_holds_tree_path_and_execution():
    task = make_task("dragging")
    scene = generate_scene(task, "cluttered", 3)
    planned = fake_trajectory(task, scene, 12)
    executed = fake_trajectory(task, scene, 9, seed=1)
    edges = np.stack([task.goal_point(planned[:-1]), task.goal_point(planned[1:])], axis=1)
    cmds = page_commands(plan_html(task, scene, edges, planned, executed))
    objs = objects(cmds)
    tree = objs["/meshcat/plan/tree"]["geometries"][0]["data"]["attributes"]["position"]
    np.testing.assert_allclose(np.frombuffer(tree["array"].data, np.float32).reshape(-1, 2, 3), edges, atol=1e-6)
    assert {"/meshcat/plan/path", "/meshcat/plan/ghosts", "/meshcat/plan/executed"} <= set(objs)
    [anim] = [c for c in cmds if c["type"] == "set_animation"]
    assert len(anim["animations"][0]["clip"]["tracks"][0]["keys"]) == len(executed)
    with pytest.raises(ValueError, match="planned_states"):
        plan_html(task, scene, None, planned[:, :5], None)


def test_rope_links_and_cylinders_are_placed_exactly():
    task = make_task("dual")
    state = np.random.default_rng(0).normal(0.0, 0.3, task.state_dim)
    pts = task.rope_points(state)
    for i in (0, 7, task.n_points - 2):
        m, scale = rope_poses(task, state)[f"rope/link_{i:02d}"]
        ends = (m @ np.diag([*scale, 1.0]) @ np.array([[0, -0.5, 0, 1], [0, 0.5, 0, 1]]).T).T[:, :3]
        np.testing.assert_allclose(ends, pts[i:i + 2], atol=1e-9)
    pole = Obstacle("cylinder", [0.2, 0.3, 0.4], [0.05, 0.4])
    _, pose = primitive_geometry(pole.primitives()[0])
    np.testing.assert_allclose(pose[:3, :3] @ [0, 1, 0], [0, 0, 1], atol=1e-12)  # meshcat's y axis stands up


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("viz") / "ds"
    cfg = CollectConfig(scenes="cluttered", trajectories=2, steps=3, seed=5, chunk_size=2)
    collect_dataset(make_task("dragging"), cfg, out, progress=False)
    return out


def test_view_command_writes_a_trajectory_page(dataset_dir, tmp_path, capsys):
    out = tmp_path / "t1.html"
    assert main(["view", str(dataset_dir), "--trajectory", "1", "--html", str(out)]) == 0
    assert "4 states" in capsys.readouterr().out
    [anim] = [c for c in page_commands(out.read_text()) if c["type"] == "set_animation"]
    assert len(anim["animations"][0]["clip"]["tracks"][0]["keys"]) == 4


@pytest.mark.parametrize("index", ["2", "-1"])
def test_view_command_refuses_a_bad_trajectory_index(dataset_dir, tmp_path, capsys, index):
    out = tmp_path / "bad.html"
    assert main(["view", str(dataset_dir), "--trajectory", index, "--html", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("rope-planning view: error: trajectory") and "out of range" in err
    assert err.count("\n") == 1 and not out.exists()


def test_view_command_refuses_missing_or_ambiguous_input(tmp_path, capsys):
    assert main(["view", "--scene", str(tmp_path / "nope.json"), "--html", str(tmp_path / "x.html")]) == 1
    assert main(["view", "--html", str(tmp_path / "x.html")]) == 1
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and "not found" in err[0] and "either --scene" in err[1]
