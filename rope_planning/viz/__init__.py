"""meshcat views of scenes, trajectories and plans: self-contained HTML pages and a live view."""

import warnings

with warnings.catch_warnings():  # meshcat's server module imports a deprecated pyzmq module
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat  # noqa: F401

from rope_planning.viz.html_export import build_scene, draw_plan, plan_html, scene_html
from rope_planning.viz.live_view import live_visualizer, show_live
from rope_planning.viz.static_window import StaticWindow, static_visualizer

__all__ = ["StaticWindow", "build_scene", "draw_plan", "live_visualizer", "plan_html", "scene_html",
           "show_live", "static_visualizer"]
