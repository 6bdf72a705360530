"""A meshcat window that records commands in memory and renders them as one self-contained HTML page.

`meshcat.Visualizer()` starts a zmq/tornado server subprocess, and its `static_html()` asks that
server for the page. `StaticWindow` keeps the same scene tree the server keeps (same replacement
rules per path) and builds the same page itself, so writing an HTML replay needs no server, no
port and no subprocess:

    vis = static_visualizer()
    vis["scene/box"].set_object(meshcat.geometry.Box([1, 1, 1]))
    html = vis.static_html()
"""

from __future__ import annotations

import base64
import html
import os
from functools import lru_cache
from typing import Any

import meshcat
import umsgpack
from meshcat.servers.tree import SceneTree, find_node, walk

from rope_planning.viz.script_json import script_json

_VIEWER_JS = os.path.join(os.path.dirname(meshcat.__file__), "viewer", "dist", "main.min.js")

# The page meshcat's own server returns for `get_scene`, except that the commands are decoded and
# applied synchronously, in order, before the first frame (the server's page fetches each one as
# a data: URL, all at once, so a large scene appears piece by piece and out of order).
_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
{css}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
{overlay}
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var commands = {commands};
for (const blob of commands) {{
  const bytes = Uint8Array.from(atob(blob), (c) => c.charCodeAt(0));
  try {{
    viewer.handle_command_bytearray(bytes);
  }} catch (err) {{
    console.error("meshcat command failed:", err);
  }}
}}
document.body.dataset.commands = commands.length;
{script}
</script>
</body>
</html>
"""


@lru_cache(maxsize=1)
def viewer_javascript() -> str:
    """meshcat's bundled viewer (three.js included), about 850 kB of JavaScript."""
    with open(_VIEWER_JS, encoding="utf-8") as f:
        return f.read()


class StaticWindow:
    """Stands in for `meshcat.visualizer.ViewerWindow`: `send(command)` and `get_scene()`, no server."""

    def __init__(self, title: str = "rope_planning"):
        self.tree = SceneTree()
        self.title = title
        self.web_url = None
        # page additions around meshcat's viewer: CSS, HTML over the canvas (legend, info panel) and
        # JavaScript run after the commands (it sees the `viewer`); see `page_panels`
        self.css = ""
        self.overlay = ""
        self.script = ""

    def send(self, command: Any) -> None:
        data = command.lower()
        packed = umsgpack.packb(data)
        kind = data["type"]
        path = [p for p in data["path"].split("/") if p]
        node = find_node(self.tree, path)
        if kind == "set_transform":
            node.transform = packed
        elif kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        elif kind == "delete":
            if path:
                find_node(self.tree, path[:-1]).pop(path[-1], None)
            else:
                self.tree = SceneTree()
        else:
            raise ValueError(f"StaticWindow cannot record meshcat command {kind!r}")

    def commands(self) -> list[bytes]:
        """The msgpack-encoded commands that rebuild the scene, in meshcat's server order."""
        out: list[bytes] = []
        for node in walk(self.tree):
            for blob in (node.object, *node.properties, node.transform, node.animation):
                if blob is not None:
                    out.append(blob)
        return out

    def get_scene(self) -> str:
        blobs = [base64.b64encode(b).decode("ascii") for b in self.commands()]
        return _PAGE.format(title=html.escape(self.title), viewer_js=viewer_javascript(), commands=script_json(blobs),
                            css=self.css, overlay=self.overlay, script=self.script)

    def close(self) -> None:
        self.tree = SceneTree()


def static_visualizer(title: str = "rope_planning") -> meshcat.Visualizer:
    """A `meshcat.Visualizer` backed by a `StaticWindow`; `.static_html()` returns the page."""
    return meshcat.Visualizer(window=StaticWindow(title))
