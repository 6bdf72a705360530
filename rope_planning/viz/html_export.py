"""Self-contained HTML pages (meshcat viewer + scene + animation inlined) that open with no server."""

from __future__ import annotations

import meshcat
import meshcat.geometry as g
import numpy as np

from rope_planning.scenes import Scene
from rope_planning.tasks import Task
from rope_planning.viz.meshcat_scene import (
    PLAN_COLOR,
    ROPE_GOAL_POINT_COLOR,
    TREE_COLOR,
    TREE_OPACITY,
    animate_rope,
    draw_environment,
    draw_rope,
    fit_camera,
    scene_points,
    set_camera,
)
from rope_planning.viz.page_panels import (
    PANEL_CSS,
    PLAN_LEGEND,
    SCENE_LEGEND,
    TREE_TOGGLE,
    clock_script,
    info_html,
    legend_html,
)
from rope_planning.viz.static_window import static_visualizer

MAX_GHOSTS = 40  # rope ghosts drawn along a planned path
MAX_TREE_EDGES = 1500  # search-tree segments drawn (an even sample of them): enough to see its reach


def scene_info(task: Task, scene: Scene, extra: dict[str, str] | None = None) -> dict[str, str]:
    """Info-panel fields of a scene: task, scene (kind, seed, obstacles), start distance to goal."""
    start = float(task.goal_distance(np.asarray(scene.start, dtype=float), scene.goal))
    what = f"{scene.kind}" + (f", seed {scene.seed}" if scene.seed is not None else "")
    return {"task": task.name, "scene": f"{what}, {len(scene.obstacles)} obstacles",
            "start distance": f"{start:.3f} m (goal: {task.goal_tolerance:g} m)", **(extra or {})}


def add_panels(vis: meshcat.Visualizer, task: Task, legend: tuple[str, ...], info: dict[str, str],
               states: np.ndarray | None, scene: Scene, fps: float, tree: bool = False) -> None:
    """Legend, info panel (with the live step and distance of an animation) and tree toggle on the page."""
    window = vis.window
    window.css = PANEL_CSS
    window.overlay = legend_html(legend) + info_html(info) + (TREE_TOGGLE if tree else "")
    if states is not None and len(states) > 1:
        step = float(task.options.action_duration)
        window.script = clock_script(fps, step, task.goal_distance(states, scene.goal))


def _states(task: Task, states: np.ndarray | None, name: str) -> np.ndarray | None:
    if states is None:
        return None
    arr = np.asarray(states, dtype=float)
    if arr.ndim == 1:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != task.state_dim or len(arr) == 0:
        raise ValueError(f"{name} must be [T, {task.state_dim}] for task {task.name!r}, got {np.shape(states)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains non-finite values")
    return arr


def build_scene(vis: meshcat.Visualizer, task: Task, scene: Scene, states: np.ndarray | None = None,
                fps: float = 4.0, extra_points: np.ndarray | None = None) -> None:
    """Draw `scene` into `vis`, the rope at `states[0]` (or the scene's start) and animate `states` [T, S]."""
    states = _states(task, states, "states")
    shown = states if states is not None else np.asarray(scene.start, dtype=float)[None]
    draw_environment(vis, task, scene.obstacles, scene.goal)
    draw_rope(vis, task, shown[0])
    if states is not None and len(states) > 1:
        animate_rope(vis, task, states, fps)
    pts = scene_points(task, scene.obstacles, scene.goal, shown)
    if extra_points is not None and len(extra_points):
        pts = np.concatenate([pts, np.asarray(extra_points, dtype=float).reshape(-1, 3)])
    set_camera(vis, *fit_camera(task, pts))


def scene_html(task: Task, scene: Scene, states: np.ndarray | None = None, fps: float = 4.0,
               info: dict[str, str] | None = None) -> str:
    """HTML page of `scene` with the rope at its start, or animated through `states` [T, S] at `fps`;
    legend and info panel (`scene_info` plus `info`) on the page."""
    vis = static_visualizer(title=f"rope_planning: {task.name} scene")
    build_scene(vis, task, scene, states, fps)
    arr = _states(task, states, "states")
    add_panels(vis, task, SCENE_LEGEND, scene_info(task, scene, info), arr, scene, fps)
    return vis.static_html()


def _line_segments(points: np.ndarray, color: int, opacity: float) -> g.LineSegments:
    """meshcat line segments from [E, 2, 3] endpoints (m)."""
    pos = np.asarray(points, dtype=np.float32).reshape(-1, 3).T
    return g.LineSegments(g.PointsGeometry(pos),
                          g.LineBasicMaterial(color=color, opacity=opacity, transparent=opacity < 1.0))


def draw_plan(vis: meshcat.Visualizer, task: Task, tree_edges: np.ndarray | None,
              planned_states: np.ndarray | None, executed_states: np.ndarray | None) -> None:
    """Search tree (faint grey-cyan segments, at most MAX_TREE_EDGES), planned goal-point path and rope
    ghosts (cyan), executed trail."""
    plan = vis["plan"]
    plan.delete()
    if tree_edges is not None and len(tree_edges):
        edges = np.asarray(tree_edges, dtype=float)
        if edges.ndim != 3 or edges.shape[1:] != (2, 3):
            raise ValueError(f"tree_edges must be [E, 2, 3], got {edges.shape}")
        if len(edges) > MAX_TREE_EDGES:
            edges = edges[np.linspace(0, len(edges) - 1, MAX_TREE_EDGES).astype(int)]
        plan["tree"].set_object(_line_segments(edges, TREE_COLOR, TREE_OPACITY))
    if planned_states is not None:
        goal_pts = task.goal_point(planned_states).astype(np.float32)
        plan["path"].set_object(g.Line(g.PointsGeometry(goal_pts.T), g.LineBasicMaterial(color=PLAN_COLOR)))
        rgb = np.array([(PLAN_COLOR >> 16) & 255, (PLAN_COLOR >> 8) & 255, PLAN_COLOR & 255]) / 255.0
        colors = np.repeat(rgb[:, None], len(goal_pts), axis=1).astype(np.float32)
        plan["path_points"].set_object(g.Points(g.PointsGeometry(goal_pts.T, colors),
                                                g.PointsMaterial(size=0.02)))
        pick = np.unique(np.linspace(0, len(planned_states) - 1, min(MAX_GHOSTS, len(planned_states))).astype(int))
        rope = task.rope_points(planned_states[pick])
        segments = np.stack([rope[:, :-1], rope[:, 1:]], axis=2).reshape(-1, 2, 3)
        plan["ghosts"].set_object(_line_segments(segments, PLAN_COLOR, 0.45))
    if executed_states is not None and len(executed_states) > 1:
        trail = task.goal_point(executed_states).astype(np.float32)
        plan["executed"].set_object(g.Line(g.PointsGeometry(trail.T),
                                           g.LineBasicMaterial(color=ROPE_GOAL_POINT_COLOR)))


def plan_html(task: Task, scene: Scene, tree_edges: np.ndarray | None, planned_states: np.ndarray | None,
              executed_states: np.ndarray | None, fps: float = 4.0, info: dict[str, str] | None = None) -> str:
    """HTML replay of a planning run.

    tree_edges [E, 2, 3]: a sample of the search tree as goal-point segments (m);
    planned_states [K, S]: the predicted path, drawn as a cyan goal-point polyline with rope ghosts;
    executed_states [M, S]: the states actually reached, animated at `fps` states per second.
    Any of the three may be None. `info`: extra info-panel fields (method, outcome as HTML, ...).
    """
    planned = _states(task, planned_states, "planned_states")
    executed = _states(task, executed_states, "executed_states")
    vis = static_visualizer(title=f"rope_planning: {task.name} plan")
    shown = executed if executed is not None else (None if planned is None else planned[:1])
    extra = [] if planned is None else [task.rope_points(planned).reshape(-1, 3)]
    if tree_edges is not None and len(tree_edges):
        extra.append(np.asarray(tree_edges, dtype=float).reshape(-1, 3))
    build_scene(vis, task, scene, shown, fps, np.concatenate(extra) if extra else None)
    draw_plan(vis, task, tree_edges, planned, executed)
    add_panels(vis, task, PLAN_LEGEND, scene_info(task, scene, info), executed, scene, fps,
               tree=tree_edges is not None and len(tree_edges) > 0)
    return vis.static_html()
