"""One self-contained HTML page of a benchmark run: run header, per-method table with paired tests,
the success plot (inline SVG), the plan-fidelity table, the time-to-success CDF, the per-scene table,
a per-trial table, and a replay of every trial in one meshcat viewer.

Each trial's replay is the list of meshcat commands `build_scene` records for its executed states
(re-simulated from the recorded actions, `benchmark.trial_export.replay_trial`); choosing a trial
deletes the viewer's scene and applies that trial's commands with meshcat's own
`Viewer.handle_command_bytearray`, so one copy of meshcat's viewer serves every replay.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Sequence
from typing import Any

import numpy as np

from rope_planning.benchmark.plan_fidelity import FIDELITY_HEAD, MISSING, fidelity_rows
from rope_planning.benchmark.report_model import won_lost_header
from rope_planning.viz.html_export import build_scene, draw_plan
from rope_planning.viz.page_panels import PANEL_CSS, SCENE_LEGEND, legend_html
from rope_planning.viz.script_json import script_json
from rope_planning.viz.static_window import static_visualizer, viewer_javascript

MAX_REPLAY_FRAMES = 150  # states per trial animation (evenly thinned, first and last kept)
REPLAY_FPS = 4.0

_CSS = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 24px auto; max-width: 1150px; color: #222; }
h1 { font-size: 22px; } h2 { font-size: 18px; margin-top: 28px; }
table.rp { border-collapse: collapse; margin: 8px 0; }
table.rp th, table.rp td { border: 1px solid #ccc; padding: 3px 8px; text-align: right; }
table.rp th { background: #f2f2f2; } table.rp td:first-child, table.rp th:first-child { text-align: left; }
tr.rp-trial { cursor: pointer; } tr.rp-trial:hover { background: #eef6ff; } tr.rp-current { background: #d8ebff; }
#replay { position: relative; width: 100%; height: 600px; border: 1px solid #ccc; overflow: hidden; }
#replay-pane { width: 100%; height: 100%; overflow: hidden; }
.rp-note { color: #666; }
"""


def _table(head: Sequence[str], rows: Sequence[Sequence[str]], row_attrs: Sequence[str] | None = None) -> str:
    out = ['<table class="rp"><tr>' + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>"]
    for i, row in enumerate(rows):
        attrs = row_attrs[i] if row_attrs else ""
        out.append(f"<tr {attrs}>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>")
    return "".join(out) + "</table>"


def _p(v: float) -> str:
    return "&lt;0.001" if v < 0.001 else f"{v:.3f}"


def methods_table(report: dict[str, Any]) -> str:
    """The per-method table of `build_report` (success, 95 % CI, distances, effort, paired tests)."""
    comps = {c["method"]: c for c in report["comparisons"]}
    base = report["baseline"]
    head = ["method", "n", "success", "95 % CI", "median final dist (m)", "mean time (s)", "attempts",
            "recoveries", "drops"] + ([won_lost_header(base), "McNemar p", "Wilcoxon p"] if base else [])
    rows = []
    for s in report["methods"]:
        row = [html.escape(s["method"]), str(s["n"]), f"{100 * s['success_rate']:.0f} %",
               f"{100 * s['ci_low']:.0f}-{100 * s['ci_high']:.0f} %", f"{s['median_final_distance']:.3f}",
               f"{s['mean_time_s']:.1f}", f"{s['mean_attempts']:.1f}", f"{s['mean_recoveries']:.1f}",
               str(s.get("drops", 0))]
        if base:
            c = comps.get(s["method"])
            row += ([f"{c['only_method']}/{c['only_baseline']} of {c['n_pairs']}", _p(c["mcnemar_p"]),
                     _p(c["wilcoxon_p"])] if c else ["—"] * 3)
        rows.append(row)
    return _table(head, rows)


def scenes_table(report: dict[str, Any]) -> str:
    """Scene x method: success (&#10003;/&#10007;), final distance (m) and time (s); "—": no trial."""
    table = report.get("scenes") or {"methods": [], "rows": []}
    rows = []
    for row in table["rows"]:
        cells = [html.escape(str(row["scene"])), str(row["solved_by"])]
        for m in table["methods"]:
            r = row["results"].get(m)
            if r is None:
                cells.append(MISSING)
                continue
            dist = "inf" if r["final_distance_m"] is None else f"{r['final_distance_m']:.3f}"
            time = MISSING if r["time_s"] is None else f"{r['time_s']:.0f} s"
            mark = '<span class="rp-ok">&#10003;</span>' if r["success"] else '<span class="rp-fail">&#10007;</span>'
            cells.append(f"{mark} {dist} m, {time}")
        rows.append(cells)
    return _table(["scene", "solved by", *table["methods"]], rows)


def replay_commands(task: Any, scene: Any, states: np.ndarray) -> list[str]:
    """base64 meshcat commands drawing `scene` and animating `states` [T, S] (thinned to at most
    MAX_REPLAY_FRAMES) with the executed goal-point trail."""
    states = np.asarray(states, dtype=float)
    if len(states) > MAX_REPLAY_FRAMES:
        states = states[np.unique(np.linspace(0, len(states) - 1, MAX_REPLAY_FRAMES).astype(int))]
    vis = static_visualizer()
    build_scene(vis, task, scene, states, REPLAY_FPS)
    draw_plan(vis, task, None, None, states)
    return [base64.b64encode(b).decode("ascii") for b in vis.window.commands()]


def report_page(title: str, header: str, report: dict[str, Any], rows: list[dict[str, Any]],
                replays: list[list[str] | None], notes: list[str], plot_svg: str | None,
                time_plot_svg: str | None = None) -> str:
    """The page. `rows`: one `trial_export.trial_row` per trial; `replays[i]`: that trial's
    `replay_commands` (None: no replay, e.g. its scene file is missing); `notes[i]`: text shown with it;
    the plots: inline SVG (None: left out)."""
    first = next((i for i, r in enumerate(replays) if r), None)
    body = [f"<h1>{html.escape(title)}</h1>", f"<p>{html.escape(header)}</p>", "<h2>Methods</h2>",
            methods_table(report),
            f'<p class="rp-note">success: final distance &le; {report["threshold_m"]:g} m; 95 % Wilson interval; '
            "paired tests on the same scenes (exact McNemar on success, Wilcoxon signed-rank on final distance)</p>"]
    if plot_svg:
        body += ["<h2>Success versus goal threshold</h2>", f'<div class="rp-plot">{plot_svg}</div>']
    if report.get("fidelity"):
        body += ["<h2>Plan fidelity</h2>", _table(FIDELITY_HEAD, [[html.escape(c) for c in r]
                                                                for r in fidelity_rows(report)]),
                 '<p class="rp-note">executed plans: plans executed in full; missed: predicted to end within the '
                 "goal tolerance, truly ended outside it; contact: MuJoCo rope-obstacle contact or a gripper path "
                 "inside an obstacle during the action; &mdash;: not in these records or nothing to measure "
                 "(docs/benchmark.md)</p>"]
    if time_plot_svg:
        body += ["<h2>Time to success</h2>", f'<div class="rp-plot">{time_plot_svg}</div>']
    if report.get("scenes"):
        body += ["<h2>Scenes</h2>", scenes_table(report)]
    trials_table, info = _trials_table(rows, replays, notes)
    body += ["<h2>Trials</h2>", '<p class="rp-note">click a row to replay it below (re-simulated from the '
             "recorded actions)</p>", trials_table]
    if first is not None:
        body += ["<h2>Replay</h2>", '<div id="replay"><div id="replay-pane"></div>',
                 legend_html((*SCENE_LEGEND, "executed")),
                 '<div class="rp-panel rp-info" id="rp-info"></div></div>']
    script = "" if first is None else _replay_script(replays, info, first)
    return (f'<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
            f"<style>{_CSS}{PANEL_CSS}</style></head><body>{''.join(body)}{script}</body></html>\n")


def _trials_table(rows: list[dict[str, Any]], replays: list[list[str] | None],
                  notes: list[str]) -> tuple[str, list[dict[str, Any]]]:
    """-> (the trials table, one row per trial, clickable where it has a replay; each trial's replay caption)."""
    trial_head = ["scene", "method", "outcome", "stop", "final dist (m)", "time (s)", "attempts", "recoveries",
                  "actions", "replay"]
    trial_rows, attrs, info = [], [], []
    for i, r in enumerate(rows):
        ok = r["success"]
        outcome = '<span class="rp-ok">success</span>' if ok else '<span class="rp-fail">failure</span>'
        dist = r["final_distance_m"]
        trial_rows.append([html.escape(str(r["scene"])), html.escape(str(r["method"])), outcome,
                           html.escape(str(r["stop_reason"])), "inf" if dist is None else f"{float(dist):.3f}",
                           f"{float(r['time_s'] or 0):.1f}", str(r["attempts"]), str(r["recoveries"]),
                           str(r["executed_actions"]), "&#9654;" if replays[i] else html.escape(notes[i] or "—")])
        attrs.append(f'class="rp-trial" data-i="{i}" onclick="show({i})"' if replays[i] else "")
        info.append({"scene": str(r["scene"]), "method": str(r["method"]), "success": bool(ok),
                     "text": f"{r['stop_reason']}, final distance " + ("inf" if dist is None else f"{float(dist):.3f}")
                             + f" m, {r['attempts']} attempts, {r['recoveries']} recoveries", "note": notes[i]})
    return _table(trial_head, trial_rows, attrs), info


def _replay_script(replays: list[list[str] | None], info: list[dict[str, Any]], first: int) -> str:
    """The viewer and the script that shows trial i's replay and caption on a click (trial `first` at load)."""
    return f"""
<script>{viewer_javascript()}</script>
<script>
var replays = {script_json(replays)};
var info = {script_json(info)};
var pane = document.getElementById("replay-pane");
var viewer = new MeshCat.Viewer(pane);
function fit() {{ viewer.set_3d_pane_size(pane.offsetWidth, pane.offsetHeight); }}  // meshcat uses the window height
window.addEventListener("load", fit); window.addEventListener("resize", fit);
function show(i) {{
  viewer.handle_command({{type: "delete", path: "/meshcat"}});
  for (const blob of replays[i]) {{
    const bytes = Uint8Array.from(atob(blob), (c) => c.charCodeAt(0));
    try {{ viewer.handle_command_bytearray(bytes); }} catch (err) {{ console.error("meshcat command failed:", err); }}
  }}
  var t = info[i], box = document.getElementById("rp-info");  // text from files: textContent only
  var name = document.createElement("b"), word = document.createElement("span");
  name.textContent = t.scene;
  word.className = t.success ? "rp-ok" : "rp-fail";
  word.textContent = t.success ? "success" : "failure";
  box.replaceChildren(name, " / " + t.method + ": ", word, document.createElement("br"), t.text);
  if (t.note) box.append(document.createElement("br"), t.note);
  document.querySelectorAll("tr.rp-trial").forEach((r) => r.classList.toggle("rp-current", r.dataset.i == i));
  document.body.dataset.shown = i;
}}
show({first}); fit();
</script>"""
