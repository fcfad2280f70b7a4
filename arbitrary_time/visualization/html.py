"""Single-file HTML export: the meshcat viewer, the scene and the animation in one page.

The page inlines meshcat's viewer bundle (``meshcat/viewer/dist/main.min.js``) and the scene as
base64 msgpack commands, so it plays offline from ``file://`` with nothing fetched; the
animation starts on open and loops. Each command runs on its own guard: an object the browser
cannot draw is replaced by a box and named at the bottom of the page, as are the meshes Python
already had to substitute (missing or unreadable files).
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Sequence

import numpy as np
import umsgpack

from ..exceptions import ParameterError, ResultIOError
from ..files import atomic_write, read_text_bounded
from ..model import RobotModel
from .animation import ForceMap, Playback, frame_indices
from .live import MAX_VIEWER_BYTES, VIEWER_JS
from .scene import Command, RobotScene

FPS = 30.0  # animation keys per second of recorded time, at most

TEMPLATE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#replay-notes {{ position: fixed; left: 8px; bottom: 8px; max-width: 60vw; max-height: 40vh;
  overflow: auto; font: 11px sans-serif; color: #333; background: rgba(255, 255, 255, 0.8);
  padding: 3px 6px; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<details id="replay-notes" style="display: {notes_display}"><summary>substitute shapes drawn
(missing or unreadable meshes)</summary><div id="replay-note-list">{notes}</div></details>
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
// [command, fallback or null, label]: each command on its own guard, so one object that
// cannot be drawn (a mesh three.js fails to parse) is replaced by its fallback and named
// below the scene instead of stopping the replay.
var commands = [
{commands}
];
function decode(b64) {{
  var text = atob(b64);
  var bytes = new Uint8Array(text.length);
  for (var k = 0; k < text.length; k++) {{ bytes[k] = text.charCodeAt(k); }}
  return bytes;
}}
function note(text) {{
  var line = document.createElement("div");
  line.textContent = text;
  document.getElementById("replay-note-list").appendChild(line);
  document.getElementById("replay-notes").style.display = "block";
}}
for (var i = 0; i < commands.length; i++) {{
  try {{
    viewer.handle_command_bytearray(decode(commands[i][0]));
  }} catch (err) {{
    console.warn("replay: " + commands[i][2] + " could not be drawn: " + err);
    if (commands[i][1] !== null) {{
      try {{ viewer.handle_command_bytearray(decode(commands[i][1])); }} catch (again) {{ }}
    }}
    note(commands[i][2] + " could not be drawn here; drawing a box instead");
  }}
}}
</script>
</body>
</html>
"""


def render_html(commands: list[Command], title: str,
                fallbacks: dict[str, Command] | None = None,
                notes: list[str] | tuple[str, ...] = ()) -> str:
    """A self-contained page running the meshcat viewer on the given commands.

    Args:
        commands: meshcat commands, applied in order, each on its own guard.
        title: the page title.
        fallbacks: per ``set_object`` path, the command drawn instead if that object fails.
        notes: lines shown under the scene (meshes drawn as substitutes).

    Raises:
        ResultIOError: meshcat's viewer bundle cannot be read.
    """
    viewer_js = read_text_bounded(VIEWER_JS, MAX_VIEWER_BYTES, "meshcat's viewer bundle",
                                  ResultIOError)
    if "</script" in viewer_js.lower():
        raise ResultIOError("meshcat's viewer bundle cannot be inlined (it contains "
                            "'</script')", str(VIEWER_JS))
    fallbacks = fallbacks or {}

    def packed(command: Command) -> str:
        return '"' + base64.b64encode(umsgpack.packb(command)).decode("ascii") + '"'

    rows = []
    for c in commands:
        fallback = fallbacks.get(c["path"]) if c["type"] == "set_object" else None
        label = json.dumps(f"{c['type']} {c.get('path', '')}")
        rows.append(f"[{packed(c)}, {packed(fallback) if fallback else 'null'}, {label}]")
    notes_html = "".join(f"<div>{html.escape(n)}</div>" for n in notes)
    return TEMPLATE.format(title=html.escape(title), viewer_js=viewer_js,
                           commands=",\n".join(rows), notes=notes_html,
                           notes_display="block" if notes else "none")


def replay_html(model: RobotModel, t: np.ndarray, q: np.ndarray, *,
                q_ghost: np.ndarray | None = None, forces: ForceMap | None = None,
                plane: tuple[np.ndarray, np.ndarray] | None = None,
                max_frames: int = 600, notes: Sequence[str] = ()) -> str:
    """The text of one self-contained HTML file that plays the trajectory offline, looping.

    The trajectory is downsampled to at most ``FPS`` keys per second of recorded time and
    ``max_frames`` keys in all; the browser interpolates between keys.

    Args:
        model: the robot.
        t: sample times, shape (N,) [s].
        q: configurations, shape (N, nq).
        q_ghost: reference configurations, shape (N, nq), drawn as a translucent arm.
        forces: name -> (points (N, 3) [m], vectors (N, 3) [N]) drawn as arrows.
        plane: (point [m], normal) of a contact plane drawn as a translucent slab.
        max_frames: most animation keys, >= 2.
        notes: lines shown under the scene (e.g. joints that left their URDF range), after
            the meshes drawn as substitutes.

    Raises:
        ParameterError: bad shapes or max_frames.
    """
    if int(max_frames) != max_frames or max_frames < 2:
        raise ParameterError("max_frames", max_frames, "an integer >= 2")
    scene = RobotScene(model)
    playback = Playback(scene, t, q, q_ghost=q_ghost, forces=forces, plane=plane)
    indices = frame_indices(playback.t, fps=FPS, max_frames=int(max_frames))
    commands = playback.setup_commands()
    if indices.size > 1:
        commands.append(playback.animation_command(indices))
    return render_html(commands, f"{model.name}: arbitrary-time replay",
                       scene.fallback_commands(), [*scene.substitutes, *notes])


def write_html(path: str | Path, model: RobotModel, t: np.ndarray, q: np.ndarray, *,
               q_ghost: np.ndarray | None = None, forces: ForceMap | None = None,
               plane: tuple[np.ndarray, np.ndarray] | None = None,
               max_frames: int = 600, notes: Sequence[str] = ()) -> Path:
    """Write :func:`replay_html` to ``path`` atomically (:func:`arbitrary_time.files.atomic_write`).

    Returns:
        The path written.

    Raises:
        ParameterError: bad shapes or max_frames.
        ResultIOError: the file cannot be written.
    """
    text = replay_html(model, t, q, q_ghost=q_ghost, forces=forces, plane=plane,
                       max_frames=max_frames, notes=notes)
    return atomic_write(path, text)
