"""On-page legend and info panel of the HTML views (plain HTML/CSS over meshcat's canvas).

The legend ends with a one-line hint where the page animates: meshcat's play/pause sits under its
"Open Controls" button (top right). It is hidden until `clock_script` (view and plan pages with an animation)
shows it, and always shown inside the report's `#replay` pane (every replay animates).
The info panel shows fixed fields (task, scene, method, outcome) and, for an animation, the step
being shown and the goal distance at that step: a small script reads meshcat's own animation clock
(`viewer.animator.time`, seconds of playback; step = round(time * fps)).
"""

from __future__ import annotations

import html
from collections.abc import Sequence

from rope_planning.viz.meshcat_scene import (
    GOAL_COLOR,
    GRIPPER_COLOR,
    OBSTACLE_COLOR,
    PLAN_COLOR,
    ROPE_COLOR,
    ROPE_GOAL_POINT_COLOR,
    TREE_COLOR,
)
from rope_planning.viz.script_json import script_json

# (label, colour, shape) of everything a view can draw; shape: "dot", "line" or "box"
LEGEND = {
    "rope": ("rope", ROPE_COLOR, "line"),
    "goal_point": ("rope point that must reach the goal", ROPE_GOAL_POINT_COLOR, "dot"),
    "gripper": ("gripper", GRIPPER_COLOR, "dot"),
    "obstacle": ("obstacle", OBSTACLE_COLOR, "box"),
    "goal": ("goal region (tolerance)", GOAL_COLOR, "dot"),
    "tree": ("search tree (goal point, sample)", TREE_COLOR, "line"),
    "plan": ("planned path (predicted)", PLAN_COLOR, "line"),
    "executed": ("executed path (goal point)", ROPE_GOAL_POINT_COLOR, "line"),
}
SCENE_LEGEND = ("rope", "goal_point", "gripper", "obstacle", "goal")
PLAN_LEGEND = (*SCENE_LEGEND, "tree", "plan", "executed")

PANEL_CSS = """
.rp-panel { position: absolute; z-index: 10; background: rgba(255,255,255,0.88); color: #222;
  font: 13px/1.35 system-ui, sans-serif; padding: 8px 10px; border-radius: 6px;
  box-shadow: 0 1px 4px rgba(0,0,0,0.25); }
.rp-legend { left: 10px; bottom: 10px; }
.rp-info { left: 10px; top: 10px; min-width: 220px; }
.rp-info table { border-collapse: collapse; }
.rp-info td { padding: 0 6px 0 0; vertical-align: top; }
.rp-info td:first-child { color: #666; }
.rp-swatch { display: inline-block; width: 14px; height: 10px; margin-right: 6px; vertical-align: middle; }
.rp-swatch.dot { border-radius: 50%; width: 10px; margin: 0 8px 0 2px; }
.rp-swatch.line { height: 3px; }
.rp-hint { display: none; margin-top: 4px; color: #555; font-size: 12px; }
#replay .rp-hint { display: block; }
.rp-ok { color: #1b7f33; font-weight: 600; } .rp-fail { color: #b3261e; font-weight: 600; }
"""


PLAYBACK_HINT = "press Open Controls (top right) for play/pause"


def _hex(color: int) -> str:
    return f"#{color:06x}"


def legend_html(keys: Sequence[str]) -> str:
    """A legend box with one swatch per drawn kind of thing (`LEGEND` keys) and the (hidden) playback hint."""
    rows = [f'<div><span class="rp-swatch {shape}" style="background:{_hex(color)}"></span>{html.escape(label)}</div>'
            for label, color, shape in (LEGEND[k] for k in keys)]
    hint = f'<div class="rp-hint" id="rp-hint">{html.escape(PLAYBACK_HINT)}</div>'
    return f'<div class="rp-panel rp-legend" id="rp-legend">{"".join(rows)}{hint}</div>'


def outcome_html(success: bool | None, text: str = "") -> str:
    if success is None:
        return html.escape(text)
    cls, word = ("rp-ok", "success") if success else ("rp-fail", "failure")
    return f'<span class="{cls}">{word}</span>' + (f" ({html.escape(text)})" if text else "")


def info_html(fields: dict[str, str], raw: Sequence[str] = ("outcome",)) -> str:
    """An info box of `fields` (label -> text; labels in `raw` hold HTML already) with a live
    'step' row (filled by `clock_script`)."""
    rows = "".join(f"<tr><td>{html.escape(k)}</td><td>{v if k in raw else html.escape(v)}</td></tr>"
                   for k, v in fields.items())
    return (f'<div class="rp-panel rp-info" id="rp-info"><table>{rows}'
            '<tr id="rp-step-row" style="display:none"><td>step</td><td id="rp-step"></td></tr>'
            '<tr id="rp-dist-row" style="display:none"><td>distance to goal</td><td id="rp-dist"></td></tr>'
            "</table></div>")


def clock_script(fps: float, step_seconds: float, distances: Sequence[float]) -> str:
    """JavaScript that shows, every 0.2 s, the animation step on screen (`viewer` = the meshcat
    Viewer), its simulated time (step x `step_seconds`) and `distances[step]` (m)."""
    return f"""
(function() {{
  var fps = {float(fps)}, dt = {float(step_seconds)}, dist = {script_json([round(float(d), 4) for d in distances])};
  if (dist.length < 2) return;
  document.getElementById("rp-step-row").style.display = "";
  document.getElementById("rp-dist-row").style.display = "";
  var hint = document.getElementById("rp-hint");
  if (hint) hint.style.display = "block";
  function tick() {{
    var t = (viewer.animator && viewer.animator.time) || 0;
    var k = Math.min(dist.length - 1, Math.max(0, Math.round(t * fps)));
    document.getElementById("rp-step").textContent =
      k + " / " + (dist.length - 1) + "  (t = " + (k * dt).toFixed(1) + " s)";
    document.getElementById("rp-dist").textContent = dist[k].toFixed(3) + " m";
  }}
  tick(); setInterval(tick, 200);
}})();
"""


TREE_TOGGLE = ('<div class="rp-panel" style="right:10px; bottom:10px"><label><input type="checkbox" checked '
               'onchange="viewer.handle_command({type: \'set_property\', path: \'/meshcat/plan/tree\', '
               'property: \'visible\', value: this.checked}); viewer.set_dirty()"> '
               'search tree</label></div>')
