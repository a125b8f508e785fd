"""The static plan page: an in-process stand-in for meshcat's server window and the HTML it writes.

Meshcat's own ``Visualizer`` and ``Animation`` build the scene; ``SceneRecorder`` stands in
for its server window so that ``Visualizer.static_html()`` assembles the page in this process
(no server, no port, no browser). The page embeds the viewer's JavaScript and every scene
command, lists the plan's steps (the current one marked) and, with ``#t=2.5`` in its address,
opens paused at 2.5 s.
"""

from __future__ import annotations

import base64
import html
import json
import warnings
from pathlib import Path

import umsgpack

from lgp.viewer_timeline import ViewerError

with warnings.catch_warnings():  # meshcat imports its server, which uses a deprecated pyzmq loop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    from meshcat.servers.tree import SceneTree, find_node, walk

VIEWER_JS = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"


class SceneRecorder:
    """In-process stand-in for meshcat's server window: keeps the scene tree the server keeps
    (same caching and reset rules) and builds the same kind of static page from it."""

    def __init__(self, title: str = "plan", info: dict | None = None):
        self.tree = SceneTree()
        self.title = title
        self.info = info or {}

    def send(self, command) -> None:
        data = command.lower()
        packed = umsgpack.packb(data)
        node = find_node(self.tree, [p for p in data["path"].split("/") if p])
        kind = data["type"]
        if kind == "set_object":
            node.object, node.properties = packed, []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        else:
            raise ViewerError(f"the static page cannot record a {kind!r} command")

    def get_scene(self) -> str:
        blobs = []
        for node in walk(self.tree):
            blobs += [node.object] if node.object is not None else []
            blobs += node.properties
            blobs += [b for b in (node.transform, node.animation) if b is not None]
        commands = ",\n".join(f'"{base64.b64encode(b).decode("ascii")}"' for b in blobs)
        info = json.dumps(self.info, ensure_ascii=False).replace("</", "<\\/")
        return _PAGE.format(title=html.escape(self.title), viewer_js=VIEWER_JS.read_text(encoding="utf-8"),
                            commands=commands, info=info)


_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#plan-info {{ position: absolute; left: 8px; bottom: 8px; max-width: 42vw; padding: 6px 10px;
  font: 12px/1.35 sans-serif; background: rgba(255, 255, 255, 0.8); border-radius: 4px; }}
#plan-info h1 {{ font-size: 14px; margin: 0 0 4px 0; }}
#plan-info ol {{ margin: 4px 0; padding-left: 22px; }}
#plan-info li.now {{ font-weight: bold; color: #b00; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<div id="plan-info"></div>
<script id="plan-scene" type="application/json">{info}</script>
<script>{viewer_js}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
[{commands}].forEach(function (b64) {{
  var text = atob(b64), bytes = new Uint8Array(text.length);
  for (var i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
  viewer.handle_command_bytearray(bytes);
}});
</script>
<script>
(function () {{
  var info = JSON.parse(document.getElementById("plan-scene").textContent);
  var pane = document.getElementById("plan-info");
  function line(tag, text) {{
    var e = document.createElement(tag); e.textContent = text; pane.appendChild(e); return e;
  }}
  line("h1", info.title);
  line("div", "arms: " + info.arms.join(", ") + "; objects: " + info.objects.join(", "));
  line("div", "fixed: " + info.fixed.join(", "));
  line("div", info.legend);
  var list = line("ol", ""), items = info.steps.map(function (s) {{
    var li = document.createElement("li");
    li.textContent = s.t0.toFixed(2) + " s  " + s.action; list.appendChild(li); return li; }});
  function mark() {{
    var t = viewer.animator.time;
    info.steps.forEach(function (s, i) {{ items[i].className = (t >= s.t0 && t < s.t1) ? "now" : ""; }});
  }}
  setInterval(mark, 100);
  var m = /t=([0-9.]+)/.exec(location.hash);
  if (m) {{  // open paused at that time
    var t = parseFloat(m[1]);
    viewer.animator.reset(); viewer.animator.pause(); viewer.animator.seek(t); viewer.animator.display_progress(t);
  }}
  var c = info.camera_target;  // meshcat's camera frame is y up: world (x, y, z) is (x, z, -y)
  viewer.controls.target.set(c[0], c[2], -c[1]); viewer.controls.update(); viewer.set_dirty();
  mark();
}})();
</script>
</body>
</html>
"""
