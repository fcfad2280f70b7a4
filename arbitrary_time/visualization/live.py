"""Live replay in a browser, from a web server that listens on a loopback address only.

meshcat's own server (``meshcat.servers.zmqserver.ZMQWebSocketBridge``, started by
``meshcat.Visualizer()``) calls tornado's ``app.listen(port)`` without an address, so its web
port accepts connections on every interface. This module does not use it: a small tornado
server in a background thread, bound to 127.0.0.1 (or ::1) only, serves meshcat's bundled
viewer (``meshcat/viewer/dist/main.min.js``) and streams the same msgpack commands over a
websocket. No zmq socket is opened. Requests whose ``Host`` header is not the loopback
address (DNS rebinding) are refused, and tornado's same-origin check guards the websocket.
"""

from __future__ import annotations

import asyncio
import ipaddress
import socket
import threading
import time
from pathlib import Path
from typing import Callable

import meshcat
import numpy as np
import tornado.httpserver
import tornado.ioloop
import tornado.netutil
import tornado.web
import tornado.websocket
import umsgpack

from ..exceptions import ConfigError, ParameterError
from ..files import read_bytes_bounded
from ..model import RobotModel
from .animation import PLANE_PATH, ForceArrows, ForceMap, Playback, check_trajectory, plane_command
from .scene import GHOST_PATH, Command, RobotScene, set_property

FRAME_PERIOD = 1.0 / 30.0  # at most 30 frames per second of wall time [s]
POLL_PERIOD = 0.05  # [s]
SYNC = "sync"  # text message the page echoes once it has applied everything before it

VIEWER_JS = Path(meshcat.viewer_assets_path()) / "dist" / "main.min.js"
MAX_VIEWER_BYTES = 64 * 2**20  # [bytes] meshcat's bundle is about 2 MB

PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>arbitrary-time live replay</title>
<style>body { margin: 0; } #meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; }
</style></head>
<body>
<div id="meshcat-pane"></div>
<script src="/main.min.js"></script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
viewer.connect("ws://" + location.host + "/ws");
var handle_binary = viewer.connection.onmessage;
viewer.connection.onmessage = function (msg) {
  if (typeof msg.data === "string") { viewer.connection.send(msg.data); return; }
  try { handle_binary(msg); }  // one object that cannot be drawn does not stop the replay
  catch (err) { console.warn("replay: a command could not be drawn: " + err); }
};
</script>
</body>
</html>
"""


def loopback_host(host: str) -> str:
    """The literal loopback address to bind for ``host`` ("localhost" is 127.0.0.1).

    Raises:
        ParameterError: ``host`` is not a loopback address.
    """
    if host == "localhost":
        return "127.0.0.1"
    try:
        if ipaddress.ip_address(host).is_loopback:
            return host
    except ValueError:
        pass
    raise ParameterError("host", host, "a loopback address (127.0.0.1 or ::1); the viewer "
                         "is never exposed on the network")


def check_speed(speed: float) -> float:
    """Playback speed as a float.

    Raises:
        ParameterError: not a finite number > 0.
    """
    speed = float(speed)
    if not (np.isfinite(speed) and speed > 0):
        raise ParameterError("speed", speed, "a finite number > 0")
    return speed


class _Hub:
    """Scene state and connected pages; used on the server's event-loop thread only."""

    def __init__(self) -> None:
        self.objects: dict[str, bytes] = {}
        self.properties: dict[tuple[str, str], bytes] = {}
        self.transforms: dict[str, bytes] = {}
        self.sockets: set[_SocketHandler] = set()
        self.synced = threading.Event()  # set once a page has loaded the scene

    def apply(self, packed: list[tuple[Command, bytes]]) -> None:
        """Record commands (so that pages opened later get the scene) and send them."""
        for command, data in packed:
            path = command["path"]
            if command["type"] == "set_object":
                self.objects[path] = data
            elif command["type"] == "set_property":
                self.properties[(path, command["property"])] = data
            else:
                self.transforms[path] = data
            for ws in list(self.sockets):
                _write(ws, data)

    def snapshot(self) -> list[bytes]:
        """Every recorded command, objects first."""
        return [*self.objects.values(), *self.properties.values(), *self.transforms.values()]


def _write(ws: tornado.websocket.WebSocketHandler, data: bytes | str) -> None:
    """Send one message, ignoring a page that has gone away (now or before it is sent)."""
    try:
        pending = ws.write_message(data, binary=isinstance(data, bytes))
    except tornado.websocket.WebSocketClosedError:
        return
    pending.add_done_callback(lambda f: f.cancelled() or f.exception())


class _LoopbackOnly(tornado.web.RequestHandler):
    """Refuse requests whose Host header is not this server's loopback address."""

    def prepare(self) -> None:
        if self.request.host not in self.settings["allowed_hosts"]:
            raise tornado.web.HTTPError(403, "unexpected Host header")


class _PageHandler(_LoopbackOnly):
    """``/``: the viewer page."""

    def get(self) -> None:
        self.set_header("Cache-Control", "no-store")
        self.write(PAGE)


class _ScriptHandler(_LoopbackOnly):
    """``/main.min.js``: meshcat's viewer bundle."""

    def get(self) -> None:
        self.set_header("Content-Type", "application/javascript")
        self.write(self.settings["viewer_js"])


class _SocketHandler(_LoopbackOnly, tornado.websocket.WebSocketHandler):
    """``/ws``: the scene so far, then "sync", then every new command (binary msgpack)."""

    def open(self) -> None:
        hub: _Hub = self.settings["hub"]
        hub.sockets.add(self)
        for data in hub.snapshot():
            _write(self, data)
        _write(self, SYNC)

    def on_message(self, message: str | bytes) -> None:
        if message == SYNC:
            self.settings["hub"].synced.set()

    def on_close(self) -> None:
        self.settings["hub"].sockets.discard(self)


class LiveViewer:
    """A browser viewer of a RobotModel, served on a loopback address (non-blocking).

    Typical use: ``url = viewer.start()``, open ``url``, ``viewer.play(t, q)``, ``close()``.

    Args:
        model: the robot.
        host: loopback address to listen on (127.0.0.1, ::1 or localhost).
        port: TCP port, or None for a free one.

    Raises:
        ParameterError: ``host`` is not a loopback address, or ``port`` is out of range.
    """

    def __init__(self, model: RobotModel, *, host: str = "127.0.0.1",
                 port: int | None = None) -> None:
        self.host = loopback_host(host)
        if port is not None and not (isinstance(port, int) and 0 < port < 65536):
            raise ParameterError("port", port, "an integer in 1..65535, or None for any free port")
        self.port = port
        self._url_host = f"[{self.host}]" if ":" in self.host else self.host
        self.scene = RobotScene(model)
        self._hub = _Hub()
        self._loop: tornado.ioloop.IOLoop | None = None
        self._stop: asyncio.Event | None = None
        self._thread: threading.Thread | None = None
        self._closed = threading.Event()
        self._ghost_loaded = False
        self._arrow_names: set[str] = set()
        self.url = ""

    # --- server ------------------------------------------------------------------------------
    def start(self) -> str:
        """Start the server thread and load the arm into the scene; returns the page's URL.

        Raises:
            ConfigError: the address/port cannot be bound (e.g. the port is in use).
        """
        started = threading.Event()
        failure: list[BaseException] = []
        self._thread = threading.Thread(target=self._serve, args=(started, failure),
                                        name="arbitrary-time-viewer", daemon=True)
        self._thread.start()
        started.wait()
        if failure:
            raise ConfigError(f"cannot listen on {self.host} port {self.port}: {failure[0]}",
                              "--port") from failure[0]
        self.url = f"http://{self._url_host}:{self.port}/"
        self.send(self.scene.object_commands() + self.scene.camera_commands())
        return self.url

    def _serve(self, started: threading.Event, failure: list[BaseException]) -> None:
        """Body of the server thread: its own event loop, until close().

        A failure before the server runs (e.g. the port is taken) is handed to start().
        """
        try:
            asyncio.run(self._main(started))
        except Exception as exc:  # reported by start(), which waits on `started`
            failure.append(exc)
        finally:
            started.set()

    async def _main(self, started: threading.Event) -> None:
        """Bind the loopback socket, serve until close(), then drop every connection."""
        sockets = tornado.netutil.bind_sockets(self.port or 0, address=self.host,
                                               flags=socket.AI_NUMERICHOST)
        self.port = sockets[0].getsockname()[1]
        allowed = {f"{h}:{self.port}" for h in (self._url_host, "localhost")}
        app = tornado.web.Application(
            [(r"/", _PageHandler), (r"/main.min.js", _ScriptHandler), (r"/ws", _SocketHandler)],
            hub=self._hub, allowed_hosts=allowed,
            viewer_js=read_bytes_bounded(VIEWER_JS, MAX_VIEWER_BYTES, "meshcat's viewer bundle"),
            websocket_max_message_size=1 << 20, log_function=lambda handler: None)
        server = tornado.httpserver.HTTPServer(app)
        server.add_sockets(sockets)
        self._loop = tornado.ioloop.IOLoop.current()
        self._stop = asyncio.Event()
        started.set()
        await self._stop.wait()
        server.stop()
        for ws in list(self._hub.sockets):
            ws.close()
        await server.close_all_connections()

    def send(self, commands: list[Command]) -> None:
        """Queue meshcat commands for every open page (thread-safe)."""
        if self._loop is None or self._closed.is_set():
            return
        packed = [(c, umsgpack.packb(c)) for c in commands]
        self._loop.add_callback(self._hub.apply, packed)

    def wait_for_viewer(self, timeout: float | None = None) -> bool:
        """Block until a page has loaded the scene; False on timeout or close() [s]."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self._hub.synced.is_set() and not self._closed.is_set():
            if deadline is not None and time.monotonic() >= deadline:
                return False
            self._hub.synced.wait(POLL_PERIOD)
        return self._hub.synced.is_set()

    @property
    def viewers(self) -> int:
        """Number of pages connected now."""
        return len(self._hub.sockets)

    def close(self) -> None:
        """Stop playback and the server, close the pages' connections; idempotent."""
        self._closed.set()
        if self._loop is not None and self._stop is not None:
            self._loop.add_callback(self._stop.set)
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._loop = None

    # --- playback ----------------------------------------------------------------------------
    def play(self, t: np.ndarray, q: np.ndarray, *, speed: float = 1.0,
             q_ghost: np.ndarray | None = None, forces: ForceMap | None = None,
             plane: tuple[np.ndarray, np.ndarray] | None = None, loop: bool = False,
             wait: bool = True) -> None:
        """Play a recorded trajectory at real time * speed; blocks until done or close().

        Frames are sent at most every FRAME_PERIOD of wall time, each showing the latest
        sample whose time has been reached.

        Args:
            t: sample times, shape (N,) [s].
            q: configurations, shape (N, nq).
            speed: playback rate relative to real time.
            q_ghost: reference configurations, shape (N, nq), drawn as a translucent arm.
            forces: name -> (points (N, 3) [m], vectors (N, 3) [N]) drawn as arrows.
            plane: (point [m], normal) of a contact plane to draw, or None.
            loop: repeat forever (until close() or Ctrl-C).
            wait: first wait until a page has loaded the scene.

        Raises:
            ParameterError: bad shapes or speed.
        """
        speed = check_speed(speed)
        playback = Playback(self.scene, t, q, q_ghost=q_ghost, forces=forces, plane=plane)
        if wait:
            self.wait_for_viewer()
        self.send(self._setup_commands(playback))
        while not self._closed.is_set():
            self._play_once(playback, speed)
            if not loop:
                break

    def _setup_commands(self, playback: Playback) -> list[Command]:
        """Ghost and arrow objects this playback needs, and hide those it does not."""
        commands: list[Command] = []
        if playback.q_ghost is not None and not self._ghost_loaded:
            commands += self.scene.object_commands(ghost=True)
            self._ghost_loaded = True
        if self._ghost_loaded:
            commands.append(set_property(GHOST_PATH, "visible", playback.q_ghost is not None))
        commands += playback.arrows.object_commands()
        names = set(playback.arrows.names)
        commands += [set_property(ForceArrows.path(n), "visible", False)
                     for n in self._arrow_names - names]
        self._arrow_names |= names
        if playback.plane is not None:
            commands += plane_command(*playback.plane, self.scene.size)
        commands.append(set_property(PLANE_PATH, "visible", playback.plane is not None))
        return commands + playback.camera_commands()

    def _play_once(self, playback: Playback, speed: float) -> None:
        """Stream the frames of one pass through the trajectory."""
        t = playback.t
        start = time.monotonic()
        shown = -1
        while not self._closed.is_set():
            now = t[0] + (time.monotonic() - start) * speed
            i = int(np.clip(np.searchsorted(t, now, side="right") - 1, 0, t.size - 1))
            if i != shown:
                self.send(playback.frame_commands(i))
                shown = i
            time.sleep(FRAME_PERIOD)
            if now >= t[-1]:
                return


def replay_live(model: RobotModel, t: np.ndarray, q: np.ndarray, *, speed: float = 1.0,
                q_ghost: np.ndarray | None = None, forces: ForceMap | None = None,
                plane: tuple[np.ndarray, np.ndarray] | None = None,
                loop: bool = False, on_ready: Callable[[str], None] | None = None,
                host: str = "127.0.0.1", port: int | None = None) -> None:
    """Replay a trajectory in the browser; blocks until it has played (forever with ``loop``).

    The server listens on ``host`` (loopback only). ``on_ready(url)`` is called once the
    scene is loaded in the server; playback starts when a page opened at ``url`` has loaded
    the scene. On Ctrl-C the server is shut down and KeyboardInterrupt propagates.

    Args:
        model: the robot.
        t: sample times, shape (N,) [s].
        q: configurations, shape (N, nq).
        speed: playback rate relative to real time.
        q_ghost: reference configurations, shape (N, nq), drawn as a translucent arm.
        forces: name -> (points (N, 3) [m], vectors (N, 3) [N]) drawn as arrows.
        plane: (point [m], normal) of a contact plane to draw, or None.
        loop: repeat forever.
        on_ready: called with the viewer's URL.
        host: loopback address to listen on.
        port: TCP port, or None for a free one.

    Raises:
        ParameterError: bad shapes, speed, port or a non-loopback host (before any socket
            opens).
        ConfigError: the port cannot be bound.
    """
    check_speed(speed)
    check_trajectory(model.nq, t, q, q_ghost, forces)
    viewer = LiveViewer(model, host=host, port=port)
    try:
        url = viewer.start()
        if on_ready is not None:
            on_ready(url)
        viewer.play(t, q, speed=speed, q_ghost=q_ghost, forces=forces, plane=plane, loop=loop)
    finally:
        viewer.close()
