"""Single-file HTML export: the meshcat viewer, the scene and the animation in one page.

The page inlines meshcat's viewer bundle (``meshcat/viewer/dist/main.min.js``) and the scene as
base64 msgpack commands, so it plays offline from ``file://`` with nothing fetched; the
animation starts on open and loops.
"""

from __future__ import annotations

import base64
import html
import os
from pathlib import Path

import numpy as np
import umsgpack

from ..exceptions import ParameterError, ResultIOError
from ..model import RobotModel
from .animation import ForceMap, Playback, frame_indices
from .live import VIEWER_JS
from .scene import Command, RobotScene

FPS = 30.0  # animation keys per second of recorded time, at most

TEMPLATE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var commands = [
{commands}
];
for (var i = 0; i < commands.length; i++) {{
  var text = atob(commands[i]);
  var bytes = new Uint8Array(text.length);
  for (var k = 0; k < text.length; k++) {{ bytes[k] = text.charCodeAt(k); }}
  viewer.handle_command_bytearray(bytes);
}}
</script>
</body>
</html>
"""


def render_html(commands: list[Command], title: str) -> str:
    """A self-contained page running the meshcat viewer on the given commands.

    Raises:
        ResultIOError: meshcat's viewer bundle cannot be read.
    """
    try:
        viewer_js = VIEWER_JS.read_text(encoding="utf-8")
    except OSError as exc:
        raise ResultIOError(f"cannot read meshcat's viewer bundle: {exc}", str(VIEWER_JS)) from exc
    if "</script" in viewer_js.lower():
        raise ResultIOError("meshcat's viewer bundle cannot be inlined (it contains "
                            "'</script')", str(VIEWER_JS))
    encoded = ",\n".join(f'"{base64.b64encode(umsgpack.packb(c)).decode("ascii")}"'
                         for c in commands)
    return TEMPLATE.format(title=html.escape(title), viewer_js=viewer_js, commands=encoded)


def write_html(path: str | Path, model: RobotModel, t: np.ndarray, q: np.ndarray, *,
               q_ghost: np.ndarray | None = None, forces: ForceMap | None = None,
               max_frames: int = 600) -> Path:
    """Write one self-contained HTML file that plays the trajectory offline, looping.

    The trajectory is downsampled to at most ``FPS`` keys per second of recorded time and
    ``max_frames`` keys in all; the browser interpolates between keys. The file is written
    atomically (a temporary file in the same folder, then ``os.replace``).

    Args:
        path: the HTML file to write.
        model: the robot.
        t: sample times, shape (N,) [s].
        q: configurations, shape (N, nq).
        q_ghost: reference configurations, shape (N, nq), drawn as a translucent arm.
        forces: name -> (points (N, 3) [m], vectors (N, 3) [N]) drawn as arrows.
        max_frames: most animation keys, >= 2.

    Returns:
        The path written.

    Raises:
        ParameterError: bad shapes or max_frames.
        ResultIOError: the file cannot be written.
    """
    if int(max_frames) != max_frames or max_frames < 2:
        raise ParameterError("max_frames", max_frames, "an integer >= 2")
    path = Path(path)
    playback = Playback(RobotScene(model), t, q, q_ghost=q_ghost, forces=forces)
    indices = frame_indices(playback.t, fps=FPS, max_frames=int(max_frames))
    commands = playback.setup_commands()
    if indices.size > 1:
        commands.append(playback.animation_command(indices))
    text = render_html(commands, f"{model.name}: arbitrary-time replay")
    _write_atomic(path, text)
    return path


def _write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to a temporary sibling of ``path``, then rename it over ``path``.

    Raises:
        ResultIOError: the folder is missing or not writable, or the disk is full.
    """
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise ResultIOError(f"cannot write the HTML file: {exc.strerror or exc}",
                            str(path)) from exc
