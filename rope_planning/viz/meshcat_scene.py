"""Draw a task's world in meshcat: table, obstacles, goal, rope and grippers, and animate the rope.

Every function takes a `meshcat.Visualizer` (live, or the in-memory one of `static_window`), so
the live view and the HTML export draw exactly the same objects. Positions are in metres, world
frame, z up. Object paths (under the visualizer's root):

    world/table, world/obstacles/<name>/<i>, world/goal, world/goal_centre
    rope/point_<i>, rope/link_<i>, grippers/gripper_<g>
"""

from __future__ import annotations

import meshcat
import meshcat.geometry as g
import meshcat.transformations as tf
import numpy as np
from meshcat.animation import Animation

from rope_planning.geometry.obstacles import Obstacle, Primitive
from rope_planning.tasks import Task

# Okabe & Ito's colour-blind-safe palette (jfly.uni-koeln.de/color); every pair, and each against the table,
# differs by CIEDE2000 >= 10 in normal and simulated protan/deutan/tritan vision (tests/test_page_colours.py)
ROPE_COLOR = 0xE69F00  # orange
ROPE_GOAL_POINT_COLOR = 0x0072B2  # blue: the rope point that must reach the goal (and its executed path)
GRIPPER_COLOR = 0xD55E00  # vermillion
OBSTACLE_COLOR = 0x555555  # dark grey
GOAL_COLOR = 0x009E73  # bluish green
PLAN_COLOR = 0xCC79A7  # reddish purple
TREE_COLOR = 0x56B4E9  # sky blue, drawn faint (TREE_OPACITY) so it does not hide the goal
TREE_OPACITY = 0.25
TABLE_COLOR = 0xE4DCCB
GROUND_COLOR = 0x9AA5B1
TABLE_THICKNESS = 0.02  # m
CAMERA_FOV = 75.0  # degrees, meshcat's default vertical field of view


def _material(color: int, opacity: float = 1.0) -> g.MeshLambertMaterial:
    return g.MeshLambertMaterial(color=color, opacity=opacity, transparent=opacity < 1.0)


def _pose(pos: np.ndarray, yaw: float = 0.0) -> np.ndarray:
    """4x4 transform: rotation `yaw` (rad) about z, then translation `pos` [3] (m)."""
    m = tf.rotation_matrix(yaw, [0.0, 0.0, 1.0])
    m[:3, 3] = pos
    return m


def primitive_geometry(prim: Primitive) -> tuple[g.Geometry, np.ndarray]:
    """meshcat geometry and 4x4 world transform of one obstacle primitive.

    meshcat (three.js) cylinders have their axis along y; obstacle cylinders stand along z.
    """
    if prim.kind == "box":
        return g.Box(list(2.0 * np.asarray(prim.size, dtype=float))), _pose(prim.pos, prim.yaw)
    radius, half_height = (float(v) for v in prim.size)
    upright = tf.rotation_matrix(np.pi / 2, [1.0, 0.0, 0.0])
    return g.Cylinder(2.0 * half_height, radius), _pose(prim.pos, prim.yaw) @ upright


def _ground_grid(workspace: np.ndarray, spacing: float = 0.1, margin: float = 0.3) -> g.LineSegments:
    """Reference lines on z = 0 under the workspace [2, 3], for tasks without a table (not a collider)."""
    lo = np.floor((workspace[0, :2] - margin) / spacing) * spacing
    hi = np.ceil((workspace[1, :2] + margin) / spacing) * spacing
    segments = [[[x, lo[1], 0.0], [x, hi[1], 0.0]] for x in np.arange(lo[0], hi[0] + 1e-9, spacing)]
    segments += [[[lo[0], y, 0.0], [hi[0], y, 0.0]] for y in np.arange(lo[1], hi[1] + 1e-9, spacing)]
    pos = np.asarray(segments, dtype=np.float32).reshape(-1, 3).T
    return g.LineSegments(g.PointsGeometry(pos), g.LineBasicMaterial(color=GROUND_COLOR))


def draw_environment(vis: meshcat.Visualizer, task: Task, obstacles: list[Obstacle], goal: np.ndarray) -> None:
    """Table (for tasks with one), obstacles and the goal sphere (radius = goal tolerance)."""
    world = vis["world"]
    world.delete()
    vis["/Grid"].set_property("visible", False)
    floor = task.floor_height()
    if floor is not None:
        half = task.table_half_size
        world["table"].set_object(g.Box([2 * half, 2 * half, TABLE_THICKNESS]), _material(TABLE_COLOR))
        world["table"].set_transform(_pose(np.array([0.0, 0.0, floor - TABLE_THICKNESS / 2])))
        vis["/Axes"].set_property("visible", False)
    else:
        world["ground_grid"].set_object(_ground_grid(task.workspace))
    for i, obstacle in enumerate(obstacles):
        name = obstacle.name or f"{obstacle.kind}{i}"
        for j, prim in enumerate(obstacle.primitives()):
            geometry, pose = primitive_geometry(prim)
            world["obstacles"][name][str(j)].set_object(geometry, _material(OBSTACLE_COLOR))
            world["obstacles"][name][str(j)].set_transform(pose)
    goal = np.asarray(goal, dtype=float)
    world["goal"].set_object(g.Sphere(task.goal_tolerance), _material(GOAL_COLOR, 0.35))
    world["goal"].set_transform(_pose(goal))
    world["goal_centre"].set_object(g.Sphere(0.15 * task.goal_tolerance), _material(GOAL_COLOR))
    world["goal_centre"].set_transform(_pose(goal))


def _segment_pose(p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, float]:
    """Rigid 4x4 transform taking a unit y-axis cylinder onto segment p->q, and the segment length (m)."""
    d = q - p
    length = float(np.linalg.norm(d))
    m = np.eye(4)
    m[:3, 3] = 0.5 * (p + q)
    if length < 1e-9:
        return m, length
    u = d / length
    axis = np.cross([0.0, 1.0, 0.0], u)
    s = float(np.linalg.norm(axis))
    if s < 1e-9:
        rot = np.eye(3) if u[1] > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        rot = tf.rotation_matrix(np.arctan2(s, u[1]), axis / s)[:3, :3]
    m[:3, :3] = rot
    return m, length


def rope_poses(task: Task, state: np.ndarray) -> dict[str, tuple[np.ndarray, list[float]]]:
    """Object path -> (rigid 4x4 transform, scale [3]) for the rope and grippers in `state` [S]."""
    state = np.asarray(state, dtype=float)
    points = task.rope_points(state)
    poses: dict[str, tuple[np.ndarray, list[float]]] = {}
    for i, p in enumerate(points):
        poses[f"rope/point_{i:02d}"] = (_pose(p), [1.0, 1.0, 1.0])
    for i in range(len(points) - 1):
        m, length = _segment_pose(points[i], points[i + 1])
        poses[f"rope/link_{i:02d}"] = (m, [1.0, max(length, 1e-6), 1.0])
    for k, grip in enumerate(task.grippers(state)):
        poses[f"grippers/gripper_{k}"] = (_pose(grip), [1.0, 1.0, 1.0])
    return poses


def draw_rope(vis: meshcat.Visualizer, task: Task, state: np.ndarray) -> None:
    """Rope as spheres joined by cylinders (rope radius), grippers as larger spheres, placed at `state` [S]."""
    vis["rope"].delete()
    vis["grippers"].delete()
    r = task.rope.radius
    link = g.Cylinder(1.0, r)
    for i in range(task.n_points):
        tip = i == task.goal_index
        vis[f"rope/point_{i:02d}"].set_object(
            g.Sphere(1.35 * r if tip else r), _material(ROPE_GOAL_POINT_COLOR if tip else ROPE_COLOR))
    for i in range(task.n_points - 1):
        vis[f"rope/link_{i:02d}"].set_object(link, _material(ROPE_COLOR))
    for k in range(task.n_grippers):
        vis[f"grippers/gripper_{k}"].set_object(g.Sphere(max(0.02, 1.6 * r)), _material(GRIPPER_COLOR))
    for path, (m, scale) in rope_poses(task, state).items():
        vis[path].set_transform(m @ np.diag([*scale, 1.0]))


def animate_rope(vis: meshcat.Visualizer, task: Task, states: np.ndarray, fps: float = 4.0,
                 repetitions: int = 1000) -> Animation:
    """Animate the rope and grippers (drawn by `draw_rope`) through `states` [T, S], one state per frame.

    `fps` = states per second of playback. The animation starts playing when the page loads and
    loops `repetitions` times; meshcat's "Animation" controls pause and scrub it.
    """
    states = np.asarray(states, dtype=float)
    if states.ndim != 2 or states.shape[1] != task.state_dim:
        raise ValueError(f"states must be [T, {task.state_dim}] for task {task.name!r}, got {states.shape}")
    anim = Animation(default_framerate=fps)
    for t, state in enumerate(states):
        frame = anim.at_frame(vis, t)
        for path, (m, scale) in rope_poses(task, state).items():
            frame[path].set_transform(m)
            frame[path].set_property("scale", "vector3", scale)
    vis.set_animation(anim, play=True, repetitions=repetitions)
    return anim


def fit_camera(task: Task, points: np.ndarray, aspect: float = 4 / 3, margin: float = 1.08
               ) -> tuple[np.ndarray, np.ndarray]:
    """(target [3], eye [3]) of a view from the front-left, above, that frames all `points` [P, 3] (m)
    in meshcat's perspective camera (vertical field of view CAMERA_FOV) of width/height `aspect`.

    Flat content (a table top) is seen from higher up than tall, 3-D content. The distance is the
    smallest at which every point projects inside the frame (times `margin`), so the content
    fills the frame whatever its shape (a sphere around it would leave tall or flat scenes small).
    """
    lo, hi = points.min(axis=0), points.max(axis=0)
    target = 0.5 * (lo + hi)
    extent = hi - lo
    flat = extent[2] < 0.3 * max(extent[0], extent[1])
    elevation = np.radians(62.0 if flat else 25.0)
    azimuth = np.radians(-125.0)
    direction = np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                          np.sin(elevation)])
    forward = -direction
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    q = np.asarray(points, dtype=float) - target
    x, y, depth = q @ right, q @ up, q @ forward
    tan_v = np.tan(np.radians(CAMERA_FOV) / 2) / margin
    tan_h = aspect * tan_v
    distance = float(np.max(np.maximum(np.abs(x) / tan_h, np.abs(y) / tan_v) - depth))
    distance = max(distance, 0.1 + float(np.max(-depth)))  # the camera stays in front of every point
    return target, target + distance * direction


def set_camera(vis: meshcat.Visualizer, target: np.ndarray, eye: np.ndarray) -> None:
    """Show the scene drawn under `vis` from `eye` [3] looking at `target` [3] (world frame, m).

    meshcat's orbit controls always look at, and orbit about, the viewer's origin. So the drawing
    (with meshcat's floor grid and axes) is shifted by -target, which puts `target` at the
    viewer's origin, and the camera is placed at eye - target. The camera position is given in the
    y-up frame /Cameras/default/rotated, where world (x, y, z) is (x, z, -y).
    """
    target = np.asarray(target, dtype=float)
    shift = _pose(-target)
    for path in ("", "/Grid", "/Axes"):
        (vis[path] if path else vis).set_transform(shift)
    d = np.asarray(eye, dtype=float) - target
    vis["/Cameras/default/rotated/<object>"].set_property("position", [float(d[0]), float(d[2]), float(-d[1])])


def scene_points(task: Task, obstacles: list[Obstacle], goal: np.ndarray, states: np.ndarray) -> np.ndarray:
    """[P, 3] points the camera should frame: workspace corners, obstacle primitives' bounding-box
    corners (whole obstacles, not only their centres), the goal and the rope in `states` [T, S]."""
    lo, hi = np.asarray(task.workspace, dtype=float)
    pts = [np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]),
           np.asarray(goal, dtype=float)[None]]
    for o in obstacles:
        for p in o.primitives():
            pts.append(_primitive_corners(p))
    pts.append(task.rope_points(np.asarray(states, dtype=float)).reshape(-1, 3))
    return np.concatenate(pts)


def _primitive_corners(prim: Primitive) -> np.ndarray:
    """[8, 3] corners of a box primitive, or of the box around an upright cylinder (m, world)."""
    if prim.kind == "box":
        half = np.asarray(prim.size, dtype=float)
    else:
        radius, half_height = (float(v) for v in prim.size)
        half = np.array([radius, radius, half_height])
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    return (_pose(np.asarray(prim.pos, dtype=float), prim.yaw)[:3, :3] @ (signs * half).T).T + np.asarray(prim.pos)
