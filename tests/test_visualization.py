"""Tests of the meshcat scene, the animation frames, the HTML export and the live server.

The live server is driven by a websocket client of our own (no browser here); the browser
checks are in test_browser.py.
"""

from __future__ import annotations

import asyncio
import base64
import ipaddress
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import tornado.websocket
import umsgpack

from arbitrary_time import ConfigError, ParameterError, ResultIOError, load_robot
from arbitrary_time.visualization import LiveViewer, RobotScene, replay_live, write_html
from arbitrary_time.visualization.animation import (
    ARROW_LENGTH,
    ForceArrows,
    Playback,
    check_trajectory,
    frame_indices,
)
from arbitrary_time.visualization.scene import FALLBACK_EDGE

TIMEOUT = 10.0  # [s] for anything that waits on the server


# --- helpers -----------------------------------------------------------------------------------
def sine_run(model, duration: float = 2.0, rate: float = 1000.0):
    """t [s] and q (N, nq): every joint swinging 0.5 rad about home."""
    t = np.arange(0.0, duration + 0.5 / rate, 1.0 / rate)
    q = model.home() + 0.5 * np.sin(2 * np.pi * t / duration)[:, None] * np.ones(model.nq)
    return t, q


def mesh_urdf(tmp_path: Path, mesh: str, *, twice: bool = False) -> Path:
    """A one-joint URDF whose link is drawn with ``mesh`` (scale 1 x 2 x 4), once or twice."""
    visual = f"""<visual><geometry><mesh filename="{mesh}" scale="1 2 4"/></geometry>
      <material name="red"><color rgba="1 0 0 1"/></material></visual>"""
    path = tmp_path / "arm.urdf"
    path.write_text(f"""<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <link name="link1">
    <inertial><origin xyz="0.5 0 0"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.08"/></inertial>
    {visual}{visual if twice else ""}
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
</robot>
""")
    return path


def decode_html_rows(text: str) -> list[tuple[dict, dict | None, str]]:
    """The [command, fallback, label] rows embedded in a page written by write_html."""
    block = text.split("var commands = [", 1)[1].split("];", 1)[0]
    rows = re.findall(r'\["([A-Za-z0-9+/=]+)", (null|"[A-Za-z0-9+/=]+"), ("[^"]*")\]', block)
    return [(umsgpack.unpackb(base64.b64decode(c)),
             None if f == "null" else umsgpack.unpackb(base64.b64decode(f.strip('"'))),
             label.strip('"')) for c, f, label in rows]


def decode_html_commands(text: str) -> list[dict]:
    """The meshcat commands embedded in a page written by write_html."""
    return [command for command, _, _ in decode_html_rows(text)]


def three_matrix(command: dict) -> np.ndarray:
    """The 4x4 object transform of a set_object command, as three.js reads it (column-major)."""
    return np.array(command["object"]["object"]["matrix"]).reshape(4, 4).T


def listening_sockets(pid: int) -> list[tuple[str, int]]:
    """(address, port) of every TCP socket in LISTEN state held by ``pid`` or its descendants.

    Reads /proc/net/tcp and /proc/net/tcp6 and matches socket inodes with the processes' fds.
    """
    parents = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents[int(stat.parent.name)] = int(fields[1])
    family, frontier = {pid}, [pid]
    while frontier:
        p = frontier.pop()
        children = [c for c, pp in parents.items() if pp == p and c not in family]
        family.update(children)
        frontier += children
    inodes = set()
    for p in family:
        for fd in Path(f"/proc/{p}/fd").glob("*"):
            try:
                target = os.readlink(fd)
            except OSError:
                continue
            if target.startswith("socket:["):
                inodes.add(target[8:-1])
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            cols = line.split()
            if cols[3] != "0A" or cols[9] not in inodes:  # 0A: LISTEN
                continue
            addr_hex, port_hex = cols[1].split(":")
            raw = bytes.fromhex(addr_hex)
            raw = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
            found.append((str(ipaddress.ip_address(raw)), int(port_hex, 16)))
    return found


class WsClient:
    """A websocket client of the live server, in its own thread and event loop.

    It collects the binary messages (decoded commands) and answers the page's "sync" like the
    viewer page does.
    """

    def __init__(self, url: str) -> None:
        self.ws_url = url.replace("http://", "ws://") + "ws"
        self.commands: list[dict] = []
        self.synced = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)
        self._thread.start()

    async def _run(self) -> None:
        ws = await tornado.websocket.websocket_connect(self.ws_url)
        while not self._stop.is_set():
            try:
                msg = await asyncio.wait_for(ws.read_message(), 0.1)
            except asyncio.TimeoutError:
                continue
            if msg is None:
                break
            if isinstance(msg, str):
                await ws.write_message(msg)
                self.synced.set()
            else:
                self.commands.append(umsgpack.unpackb(msg))
        ws.close()

    def drain(self, quiet: float = 0.3) -> None:
        """Wait until no message has arrived for ``quiet`` seconds (at most TIMEOUT)."""
        deadline = time.monotonic() + TIMEOUT
        count = -1
        while count != len(self.commands) and time.monotonic() < deadline:
            count = len(self.commands)
            time.sleep(quiet)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(TIMEOUT)


@pytest.fixture(scope="module")
def twolink():
    return load_robot("twolink")


# --- scene -------------------------------------------------------------------------------------
def test_twolink_scene_has_coloured_cylinders_placed_by_kinematics(twolink):
    scene = RobotScene(twolink)
    commands = scene.object_commands()
    assert [c["path"] for c in commands] == scene.paths and len(commands) == 2
    for command, rgb in zip(commands, ((0.2, 0.4, 0.8), (0.9, 0.5, 0.1))):  # URDF colours
        obj = command["object"]
        assert obj["geometries"][0]["type"] == "CylinderGeometry"
        assert obj["geometries"][0]["height"] == pytest.approx(1.0)
        assert obj["geometries"][0]["radiusTop"] == pytest.approx(0.03)
        color = obj["materials"][0]["color"]
        assert [color >> 16, (color >> 8) & 255, color & 255] == pytest.approx(
            255 * np.array(rgb), abs=1)
        assert three_matrix(command) @ [0, 1, 0, 0] == pytest.approx([0, 0, 1, 0])  # y -> z
    q = np.array([0.3, -0.7])
    T = scene.placements(q)
    data = twolink.model.createData()
    pin.forwardKinematics(twolink.model, data, q)
    elbow = data.oMi[2].translation
    assert np.allclose(T[0][:3, 3], 0.5 * elbow)  # link 1's cylinder is centred on the link
    forearm = np.array([np.cos(0.3 - 0.7), 0.0, np.sin(0.3 - 0.7)])
    assert np.allclose(elbow, [np.cos(0.3), 0.0, np.sin(0.3)])
    assert np.allclose(T[1][:3, 3], elbow + 0.5 * forearm)
    assert scene.size == pytest.approx(2.0)


@pytest.mark.parametrize("name, count", [("panda", 11), ("ur5", 7)])
def test_mesh_robots_load_their_collada_files(name, count):
    model = load_robot(name)
    scene = RobotScene(model)
    commands = scene.object_commands()
    assert len(commands) == count
    for c in commands:
        (geometry,) = c["object"]["geometries"]
        assert geometry["type"] == "_meshfile_geometry" and geometry["format"] == "dae"
        assert "<COLLADA" in geometry["data"]
        assert c["object"]["object"]["matrix"] == pytest.approx(np.eye(4).flatten())  # scale 1
    assert scene.placements(model.home()).shape == (count, 4, 4)


def test_ghost_copy_is_translucent(twolink):
    commands = RobotScene(twolink).object_commands(ghost=True)
    assert all(c["path"].startswith("/meshcat/ghost/") for c in commands)
    for c in commands:
        material = c["object"]["materials"][0]
        assert material["transparent"] and 0 < material["opacity"] < 1


@pytest.mark.parametrize("content", [None, b"solid garbage\nnot an stl\n"],
                         ids=["missing", "unreadable"])
def test_bad_mesh_falls_back_to_a_box_with_one_warning(tmp_path, content):
    if content is not None:
        (tmp_path / "link.stl").write_bytes(content)
    model = load_robot(mesh_urdf(tmp_path, "link.stl", twice=True))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = RobotScene(model)
        commands = scene.object_commands()
    messages = [str(w.message) for w in caught if issubclass(w.category, UserWarning)]
    assert len(messages) == 1 and "link.stl" in messages[0]
    assert len(commands) == 2
    for c in commands:
        geometry = c["object"]["geometries"][0]
        assert geometry["type"] == "BoxGeometry"
        edges = [geometry["width"], geometry["height"], geometry["depth"]]
        assert edges == pytest.approx(FALLBACK_EDGE * np.array([0.25, 0.5, 1.0]))
        assert c["object"]["materials"][0]["color"] == 0xFF0000


def test_readable_stl_mesh_is_drawn_from_its_file_with_its_scale(tmp_path):
    triangle = np.array([[0, 0, 1], [0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype="<f4")
    body = b"\0" * 80 + np.uint32(1).tobytes() + triangle.tobytes() + b"\0\0"
    (tmp_path / "tri.stl").write_bytes(body)  # a binary STL holding one triangle
    model = load_robot(mesh_urdf(tmp_path, "tri.stl"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        (command,) = RobotScene(model).object_commands()
    obj = command["object"]
    assert obj["geometries"][0]["format"] == "stl"
    assert np.array(obj["object"]["matrix"]).reshape(4, 4) == pytest.approx(
        np.diag([1.0, 2.0, 4.0, 1.0]))


# --- trajectories and frames -------------------------------------------------------------------
def test_frame_indices_downsample_long_runs():
    t = np.arange(0.0, 10.0 + 1e-9, 1e-3)
    idx = frame_indices(t, fps=30.0)
    assert idx[0] == 0 and idx[-1] == t.size - 1
    assert np.all(np.diff(idx) > 0) and idx.size == 301
    assert np.allclose(np.diff(t[idx]), 1 / 30, atol=1e-3)
    capped = frame_indices(t, fps=30.0, max_frames=50)
    assert capped.size == 50 and capped[-1] == t.size - 1
    short = np.array([0.0, 0.01, 0.02])
    assert list(frame_indices(short, fps=30.0)) == [0, 2]
    assert list(frame_indices(np.array([1.0]))) == [0]


def test_trajectory_shapes_are_checked(twolink):
    t, q = sine_run(twolink, rate=100.0)
    with pytest.raises(ParameterError, match="q"):
        check_trajectory(twolink.nq, t, q[:, :1])
    with pytest.raises(ParameterError, match="t"):
        check_trajectory(twolink.nq, t[::-1], q)
    with pytest.raises(ParameterError, match="q_ghost"):
        check_trajectory(twolink.nq, t, q, q_ghost=q[:-1])
    with pytest.raises(ParameterError, match="points"):
        check_trajectory(twolink.nq, t, q, forces={"true": (np.zeros((3, 3)), np.zeros((3, 3)))})


def test_force_arrows_share_one_scale_and_hide_zero_forces():
    points = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 0, 0], [np.nan, 0, 0]])
    vectors = np.array([[0.0, 0, 20.0], [-10.0, 0, 0], [0, 0, 1e-6], [0.0, 0, 5.0]])
    arrows = ForceArrows({"true": (points, vectors), "estimated": (points, vectors / 2)},
                         size=1.0)
    assert arrows.scale == pytest.approx(ARROW_LENGTH / 20.0)
    poses, visible = arrows.states(0)
    group, shaft, head = (poses[f"/meshcat/forces/true{s}"] for s in ("", "/shaft", "/head"))
    assert visible["/meshcat/forces/true"]
    assert head[2, 3] + 0.05 == pytest.approx(ARROW_LENGTH)  # shaft + head = full length
    assert shaft[2, 2] == pytest.approx(head[2, 3])
    poses, visible = arrows.states(1)
    assert np.allclose(poses["/meshcat/forces/true"][:3, 2], [-1, 0, 0])  # along the force
    assert np.allclose(poses["/meshcat/forces/true"][:3, 3], [1, 0, 0])  # from its point
    assert not arrows.states(2)[1]["/meshcat/forces/true"]  # ~0 N
    assert not arrows.states(3)[1]["/meshcat/forces/true"]  # NaN point
    commands = arrows.object_commands()
    assert [c["path"] for c in commands] == [
        "/meshcat/forces/true/shaft", "/meshcat/forces/true/head",
        "/meshcat/forces/estimated/shaft", "/meshcat/forces/estimated/head"]
    shaft_matrix, head_matrix = (three_matrix(c) for c in commands[:2])
    # three.js cylinders span y in [-h/2, h/2], the cone's tip at +h/2: the shaft must run
    # from the point (z = 0) to z = 1 and the head's tip end at z = h, both along +z.
    assert shaft_matrix @ [0, -0.5, 0, 1] == pytest.approx([0, 0, 0, 1])
    assert shaft_matrix @ [0, 0.5, 0, 1] == pytest.approx([0, 0, 1, 1])
    assert head_matrix @ [0, 0.025, 0, 1] == pytest.approx([0, 0, 0.05, 1])


def test_animation_keys_follow_the_samples(twolink):
    t, q = sine_run(twolink)
    playback = Playback(RobotScene(twolink), t, q, q_ghost=q[::-1])
    idx = frame_indices(t, fps=30.0, max_frames=20)
    command = playback.animation_command(idx)
    assert command["options"] == {"play": True, "repetitions": float("inf")}
    clips = {a["path"]: a["clip"] for a in command["animations"]}
    assert set(clips) == set(playback.scene.paths + playback.scene.ghost_paths)
    position = clips[playback.scene.paths[1]]["tracks"][0]
    assert position["name"] == ".position" and len(position["keys"]) == idx.size
    k = 7
    assert position["keys"][k]["time"] == pytest.approx(t[idx[k]])
    expected = playback.scene.placements(q[idx[k]])[1][:3, 3]
    assert position["keys"][k]["value"] == pytest.approx(expected)


# --- HTML export -------------------------------------------------------------------------------
def test_write_html_is_self_contained_and_atomic(tmp_path, twolink):
    t, q = sine_run(twolink, duration=60.0, rate=200.0)
    f = np.c_[np.sin(t), 0 * t, np.cos(t)]
    p = np.tile([1.0, 0.0, 0.0], (t.size, 1))
    out = write_html(tmp_path / "run.html", twolink, t, q, q_ghost=q[::-1],
                     forces={"true": (p, f), "estimated": (p, 0.9 * f)}, max_frames=100)
    assert out == tmp_path / "run.html"
    assert [x.name for x in tmp_path.iterdir()] == ["run.html"]  # no temporary file left
    text = out.read_text()
    assert "MeshCat.Viewer" in text and len(text) > 800_000  # the viewer bundle is inlined
    assert not re.search(r"<script[^>]*\bsrc\s*=", text, re.I)
    assert not re.search(r"""\b(src|href)\s*=\s*["']?\s*(https?:)?//""", text, re.I)
    assert not re.search(r"<link\b", text, re.I)
    commands = decode_html_commands(text)
    kinds = [c["type"] for c in commands]
    assert kinds.count("set_object") == 2 + 2 + 4 + 2  # arm, ghost, two arrows, floor + axes
    rows = decode_html_rows(text)
    assert len(rows) == len(commands) == text.count('", null, "') + 2  # the arm has fallbacks
    assert [f["path"] for _, f, _ in rows if f is not None] == [c["path"] for c in commands[:2]]
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    assert animation["options"]["play"] and animation["options"]["repetitions"] == float("inf")
    keys = animation["animations"][0]["clip"]["tracks"][0]["keys"]
    assert len(keys) == 100 and keys[-1]["time"] == pytest.approx(60.0)


def test_write_html_reports_unwritable_paths(tmp_path, twolink):
    t, q = sine_run(twolink, rate=50.0)
    with pytest.raises(ResultIOError):
        write_html(tmp_path / "missing" / "run.html", twolink, t, q)
    with pytest.raises(ParameterError, match="max_frames"):
        write_html(tmp_path / "run.html", twolink, t, q, max_frames=1)


# --- live server -------------------------------------------------------------------------------
def test_live_viewer_listens_on_loopback_only(twolink):
    before = set(listening_sockets(os.getpid()))
    viewer = LiveViewer(twolink)
    try:
        url = viewer.start()
        assert url == f"http://127.0.0.1:{viewer.port}/"
        opened = set(listening_sockets(os.getpid())) - before
        assert opened == {("127.0.0.1", viewer.port)}
        for address, _ in listening_sockets(os.getpid()):
            assert ipaddress.ip_address(address).is_loopback, address
    finally:
        viewer.close()
    assert ("127.0.0.1", viewer.port) not in listening_sockets(os.getpid())


def test_live_viewer_on_ipv6_loopback(twolink):
    viewer = LiveViewer(twolink, host="::1")
    try:
        assert viewer.start() == f"http://[::1]:{viewer.port}/"
        assert ("::1", viewer.port) in listening_sockets(os.getpid())
    finally:
        viewer.close()


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "192.168.1.10", "example.com", ""])
def test_non_loopback_hosts_are_refused(twolink, host):
    with pytest.raises(ParameterError, match="loopback"):
        LiveViewer(twolink, host=host)


def test_live_viewer_serves_the_page_and_refuses_foreign_hosts(twolink):
    viewer = LiveViewer(twolink)
    try:
        url = viewer.start()
        with urllib.request.urlopen(url, timeout=TIMEOUT) as page:
            assert b"/main.min.js" in page.read()
        with urllib.request.urlopen(url + "main.min.js", timeout=TIMEOUT) as script:
            assert b"MeshCat" in script.read()
        forged = urllib.request.Request(url, headers={"Host": f"evil.example:{viewer.port}"})
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(forged, timeout=TIMEOUT)
        assert err.value.code == 403
    finally:
        viewer.close()


def test_live_viewer_streams_scene_then_frames(twolink):
    t, q = sine_run(twolink, duration=0.3)
    f = np.c_[0 * t, 0 * t, 5 + t]
    viewer = LiveViewer(twolink)
    try:
        client = WsClient(viewer.start())
        assert viewer.wait_for_viewer(TIMEOUT) and client.synced.wait(TIMEOUT)
        viewer.play(t, q, speed=2.0, q_ghost=q, forces={"true": (0 * f, f)})
        client.drain()
        client.close()
    finally:
        viewer.close()
    kinds = [(c["type"], c["path"]) for c in client.commands]
    assert kinds[0] == ("set_object", "/meshcat/robot/00_link1_0")
    transforms = [c for c in client.commands if c["type"] == "set_transform"
                  and c["path"] == "/meshcat/robot/01_link2_0"]
    assert 3 <= len(transforms) <= 0.3 / 2 * 30 + 3  # about 30 frames/s of wall time
    last = np.array(transforms[-1]["matrix"]).reshape(4, 4).T
    assert last == pytest.approx(RobotScene(twolink).placements(q[-1])[1])
    assert ("set_object", "/meshcat/ghost/00_link1_0") in kinds
    assert ("set_object", "/meshcat/forces/true/shaft") in kinds


def test_replay_live_calls_back_and_returns_when_done(twolink):
    t, q = sine_run(twolink, duration=0.2)
    urls, clients = [], []

    def on_ready(url: str) -> None:
        urls.append(url)
        clients.append(WsClient(url))

    replay_live(twolink, t, q, on_ready=on_ready)
    clients[0].close()
    assert urls[0].startswith("http://127.0.0.1:")
    assert any(c["type"] == "set_transform" for c in clients[0].commands)


def test_replay_live_rejects_bad_input_before_listening(twolink):
    t, q = sine_run(twolink, rate=50.0)
    ready = []
    with pytest.raises(ParameterError, match="speed"):
        replay_live(twolink, t, q, speed=0.0, on_ready=ready.append)
    with pytest.raises(ParameterError, match="q"):
        replay_live(twolink, t, q[:, :1], on_ready=ready.append)
    assert ready == []


def test_a_busy_port_is_reported(twolink):
    with pytest.raises(ParameterError, match="port"):
        LiveViewer(twolink, port=70000)
    first = LiveViewer(twolink)
    try:
        first.start()
        with pytest.raises(ConfigError, match="cannot listen"):
            LiveViewer(twolink, port=first.port).start()
    finally:
        first.close()


CTRL_C_SCRIPT = """
import numpy as np, sys
from arbitrary_time import load_robot
from arbitrary_time.visualization import replay_live
model = load_robot("twolink")
t = np.linspace(0.0, 1.0, 101)
replay_live(model, t, np.zeros((101, 2)), loop=True,
            on_ready=lambda url: print(url, flush=True))
"""


def test_ctrl_c_stops_replay_live_and_frees_the_port():
    proc = subprocess.Popen([sys.executable, "-c", CTRL_C_SCRIPT], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        url = proc.stdout.readline().strip()
        port = int(url.rsplit(":", 1)[1].strip("/"))
        client = WsClient(url)  # playing, in a loop, to a connected page
        assert client.synced.wait(TIMEOUT)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=TIMEOUT)
        client.close()
    finally:
        proc.kill()
    assert "KeyboardInterrupt" in err
    assert any(c["type"] == "set_transform" for c in client.commands)
    with socket.socket() as probe:  # the port is free again
        probe.bind(("127.0.0.1", port))


# --- framing, floor, contact plane, substitute meshes ---------------------------------------
def _view(commands: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """Scene shift (translation of /meshcat) and camera position in world axes [m]."""
    (shift,) = [c for c in commands if c["type"] == "set_transform" and c["path"] == "/meshcat"]
    (camera,) = [c for c in commands if c.get("property") == "position"]
    x, y, z = camera["value"]  # the camera's frame is y-up: world (x, y, z) = (x, -z, y)
    return np.array(shift["matrix"][12:15]), np.array([x, -z, y])


def test_camera_frames_the_whole_motion_and_the_floor_is_the_base_plane(twolink):
    t = np.linspace(0.0, 4.0, 401)
    q = twolink.home() + np.c_[np.pi * t / 4, 0 * t]  # a half turn away from home
    scene = RobotScene(twolink)
    commands = Playback(scene, t, q).setup_commands()
    shift, camera = _view(commands)
    points = np.vstack([scene.frame_origins(qi) for qi in q[::20]]) + shift
    distance = np.linalg.norm(camera)
    # every point of the motion is inside the camera's view cone (75 deg field of view)
    to_points = points - camera
    cosines = (to_points @ (-camera)) / (np.linalg.norm(to_points, axis=1) * distance)
    angles = np.degrees(np.arccos(cosines.clip(-1, 1)))
    assert angles.max() < 37.5, angles.max()
    home_only = scene.camera_commands()
    assert np.linalg.norm(_view(home_only)[1]) < distance  # home alone is framed tighter
    hidden = {c["path"] for c in commands if c.get("property") == "visible"
              and c["value"] is False}
    assert {"/Grid", "/Axes"} <= hidden  # meshcat's own grid is replaced by the floor
    (floor,) = [c for c in commands if c.get("path") == "/meshcat/floor"]
    packed = floor["object"]["geometries"][0]["data"]["attributes"]["position"]["array"]
    position = np.frombuffer(packed.data, dtype=np.float32).reshape(-1, 3)
    assert len(position) > 20 and np.all(position[:, 2] == 0.0)  # base plane, moved with it


def test_contact_plane_is_drawn_where_the_environment_puts_it(tmp_path, twolink):
    from arbitrary_time.visualization.animation import PLANE_PATH

    t, q = sine_run(twolink, rate=50.0)
    point, normal = np.array([0.5, 0.2, -0.3]), np.array([0.0, 0.0, 1.0])
    text = write_html(tmp_path / "plane.html", twolink, t, q, plane=(point, normal)).read_text()
    commands = decode_html_commands(text)
    assert any(c["type"] == "set_object" and c["path"] == PLANE_PATH for c in commands)
    (pose,) = [c for c in commands if c["type"] == "set_transform" and c["path"] == PLANE_PATH]
    assert np.allclose(np.array(pose["matrix"][12:15]), point - [0, 0, 0.001])


def test_substituted_meshes_are_named_on_the_page(tmp_path):
    model = load_robot(mesh_urdf(tmp_path, "absent.stl"))
    t, q = sine_run(model, rate=50.0)
    with pytest.warns(UserWarning, match="absent.stl"):
        text = write_html(tmp_path / "page.html", model, t, q).read_text()
    notes = text.split('<div id="replay-note-list">', 1)[1].split("</details>", 1)[0]
    assert "absent.stl" in notes and "drawing a box instead" in notes
