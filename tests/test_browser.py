"""Browser tests: headless Debian chromium renders the HTML export and the live viewer.

Chromium runs with WebGL on SwiftShader and all networking sent to a dead proxy
(127.0.0.1:9), so a page that fetched anything from the network would lose it; loopback stays
direct, which the live viewer needs. Each check compares screenshots: the arm's orange link
must be drawn (an empty scene has none), and two moments of the animation must differ. Every
page's console is read from chromium's log: any message that is not one of the informational
lines in ``BENIGN_CONSOLE`` fails the test (the tests that force a failure allow exactly its
messages). Pybullet's arms are drawn from the vendored corpus, whose meshes are absent, so
their substitute shapes are drawn and named; example-robot-data's meshes still draw.
Needs ``apt-get install -y chromium``; skipped when /usr/bin/chromium is missing.
"""

from __future__ import annotations

import base64
import contextlib
import html
import json
import os
import select
import signal
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from arbitrary_time import load_robot
from arbitrary_time.exceptions import MeshFallbackWarning
from arbitrary_time.visualization import LiveViewer, write_html

CHROMIUM = Path("/usr/bin/chromium")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--proxy-server=http://127.0.0.1:9", "--window-size=800,600", "--hide-scrollbars"]
LAUNCH_TIMEOUT = 90.0  # [s]
MIN_ARM_PIXELS = 300  # the orange forearm covers ~1500 pixels of 800 x 600
MIN_CHANGED_PIXELS = 300

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.is_file(),
                       reason="needs Debian's chromium at /usr/bin/chromium "
                              "(apt-get install -y chromium)"),
]

EMPTY_URDF = """<?xml version="1.0"?>
<robot name="empty">
  <link name="base"/>
  <link name="link1">
    <inertial><origin xyz="0.5 0 0"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.08"/></inertial>
  </link>
  <link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="link1"/><child link="tool"/>
    <origin xyz="2 0 0"/></joint>
</robot>
"""  # no visual geometry; 2 m long like the twolink, so the camera frames it alike


def screenshot(target: str, out: Path, budget_ms: int) -> np.ndarray:
    """RGB pixels (600, 800, 3) in [0, 1] of ``target`` after ``budget_ms`` of virtual time.

    The PNG is kept at ``out``. Fails if the page wrote anything to its console other than the
    informational lines in ``BENIGN_CONSOLE``.
    """
    img, lines = console_lines(target, out, budget_ms)
    assert unexpected(lines) == [], "console messages:\n" + "\n".join(lines)
    return img


BENIGN_CONSOLE = ("GPU stall due to ReadPixels", "THREE.ColladaLoader: File version",
                  "Automatic fallback to software WebGL")
"""Console lines that are information, not errors (every other console line fails a test)."""

THIRDPARTY = Path(__file__).parent / "urdf_thirdparty" / "pybullet"


def run_chromium(profile: Path, args: list[str]) -> subprocess.CompletedProcess:
    """One headless chromium command; a launch that hangs past LAUNCH_TIMEOUT is retried once.

    A hung launch (chromium itself stuck: seen once on a loaded CI machine) is killed with all
    its child processes and run again on a fresh profile; a second hang fails the test.
    """
    for attempt, folder in enumerate((profile, profile.with_name(profile.name + "-again"))):
        proc = subprocess.Popen([str(CHROMIUM), *FLAGS, f"--user-data-dir={folder}", *args],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)
        try:
            stdout, stderr = proc.communicate(timeout=LAUNCH_TIMEOUT)
            return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            if attempt:
                raise
            warnings.warn(f"chromium hung for {LAUNCH_TIMEOUT} s; relaunched once", stacklevel=2)
    raise AssertionError("unreachable")


def console_lines(target: str, out: Path, budget_ms: int) -> tuple[np.ndarray, list[str]]:
    """Pixels as :func:`screenshot`, and the page's console messages (chromium's log)."""
    profile = out.with_suffix(".profile")
    run = run_chromium(profile, ["--enable-logging=stderr", "--v=0", f"--screenshot={out}",
                                 f"--virtual-time-budget={budget_ms}", target])
    assert out.is_file(), f"chromium wrote no screenshot:\n{run.stderr[-2000:]}"
    lines = [ln for ln in run.stderr.splitlines() if ":CONSOLE" in ln]
    return matplotlib.image.imread(out)[..., :3], lines


def unexpected(lines: list[str], allowed: tuple[str, ...] = ()) -> list[str]:
    """Console lines that are neither benign nor explicitly allowed."""
    return [ln for ln in lines if not any(b in ln for b in BENIGN_CONSOLE + allowed)]


def page_dom(target: str, out: Path, budget_ms: int) -> str:
    """The page's DOM after ``budget_ms`` of virtual time."""
    run = run_chromium(out, ["--dump-dom", f"--virtual-time-budget={budget_ms}", target])
    return run.stdout


def light_pixels(img: np.ndarray) -> int:
    """Nearly white or light grey pixels (the arm's URDF colours; the background is blue)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(np.count_nonzero((r > 0.6) & (g > 0.6) & (np.abs(r - b) < 0.15)))


def orange_pixels(img: np.ndarray) -> int:
    """Pixels of the twolink's shaded orange forearm (URDF colour 0.9, 0.5, 0.1)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(np.count_nonzero((r > 0.5) & (g > 0.2) & (g < 0.75 * r) & (b < 0.25)))


def changed_pixels(a: np.ndarray, b: np.ndarray) -> int:
    """Pixels whose colour differs by more than 0.1 in some channel."""
    return int(np.count_nonzero(np.abs(a - b).max(axis=-1) > 0.1))


def test_html_export_draws_the_arm_and_animates_offline(tmp_path):
    model = load_robot("twolink")
    t = np.linspace(0.0, 4.0, 2001)
    q = model.home() + np.c_[1.2 * np.sin(np.pi * t / 4), 0.9 * np.sin(np.pi * t / 4)]
    page = write_html(tmp_path / "twolink.html", model, t, q)
    empty_model = load_robot(_write(tmp_path / "empty.urdf", EMPTY_URDF))
    empty = write_html(tmp_path / "empty.html", empty_model, t, q[:, :1])

    early = screenshot(page.as_uri(), tmp_path / "html_1500ms.png", 1500)
    late = screenshot(page.as_uri(), tmp_path / "html_3500ms.png", 3500)
    blank = screenshot(empty.as_uri(), tmp_path / "empty_1500ms.png", 1500)

    assert early.shape == (600, 800, 3)
    assert orange_pixels(early) > MIN_ARM_PIXELS and orange_pixels(late) > MIN_ARM_PIXELS
    assert orange_pixels(blank) < MIN_ARM_PIXELS / 3
    assert changed_pixels(early, blank) > MIN_ARM_PIXELS
    assert changed_pixels(early, late) > MIN_CHANGED_PIXELS  # the animation plays


class PipeBrowser:
    """Chromium driven over its DevTools pipe, in real time (no virtual-time budget).

    The live viewer's page keeps receiving frames, so it is never idle; the command-line
    ``--virtual-time-budget`` screenshot depends on idle time to advance its clock, and once
    hung a loaded CI machine for the whole launch timeout. Here the test itself says when to
    shoot: after the viewer's server has seen the page load the scene. Commands go to
    chromium's fd 3 and replies come from fd 4, each a JSON object ended by NUL.
    """

    def __init__(self, profile: Path, log: Path) -> None:
        to_chromium, self._commands = os.pipe()
        self._replies, from_chromium = os.pipe()
        self._log = log.open("w")
        # a small Python trampoline moves the pipe ends to fds 3 and 4, then becomes chromium
        trampoline = (f"import os, sys; os.dup2({to_chromium}, 3); os.dup2({from_chromium}, 4); "
                      "os.execv(sys.argv[1], sys.argv[1:])")
        self.proc = subprocess.Popen(
            [sys.executable, "-c", trampoline, str(CHROMIUM), *FLAGS, "--enable-logging=stderr",
             "--v=0", f"--user-data-dir={profile}", "--remote-debugging-pipe", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=self._log, stderr=self._log,
            pass_fds=(to_chromium, from_chromium), start_new_session=True)
        os.close(to_chromium)
        os.close(from_chromium)
        self._buffer = b""
        self._last_id = 0
        self.log = log
        target = self.call("Target.createTarget", url="about:blank", newWindow=True,
                           width=800, height=600)["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target,
                                 flatten=True)["sessionId"]
        self.call("Emulation.setDeviceMetricsOverride", session=self.session, width=800,
                  height=600, deviceScaleFactor=1, mobile=False)

    def call(self, method: str, session: str | None = None, **params) -> dict:
        """Send one DevTools command and return its result (fails after LAUNCH_TIMEOUT)."""
        self._last_id += 1
        message: dict = {"id": self._last_id, "method": method, "params": params}
        if session is not None:
            message["sessionId"] = session
        os.write(self._commands, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + LAUNCH_TIMEOUT
        while True:
            while b"\0" in self._buffer:
                raw, self._buffer = self._buffer.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self._last_id:
                    assert "error" not in reply, f"{method}: {reply['error']}"
                    return reply["result"]
            left = deadline - time.monotonic()
            assert left > 0, f"chromium did not answer {method} in {LAUNCH_TIMEOUT} s"
            if select.select([self._replies], [], [], left)[0]:
                chunk = os.read(self._replies, 1 << 20)
                assert chunk, f"chromium exited:\n{self.log.read_text()[-2000:]}"
                self._buffer += chunk

    def screenshot(self, out: Path) -> np.ndarray:
        """RGB pixels (600, 800, 3) in [0, 1] of the page now; the PNG is kept at ``out``."""
        data = self.call("Page.captureScreenshot", session=self.session, format="png")["data"]
        out.write_bytes(base64.b64decode(data))
        return matplotlib.image.imread(out)[..., :3]

    def close(self) -> list[str]:
        """Quit chromium; returns the pages' console messages (chromium's log)."""
        try:
            self.call("Browser.close")
            self.proc.wait(LAUNCH_TIMEOUT)
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGKILL)  # and chromium's helper processes
            self.proc.wait()
            self._log.close()
            os.close(self._commands)
            os.close(self._replies)
        return [ln for ln in self.log.read_text().splitlines() if ":CONSOLE" in ln]


def test_live_viewer_draws_the_arm_and_moves(tmp_path):
    model = load_robot("twolink")
    t = np.linspace(0.0, 60.0, 6001)
    q = model.home() + np.c_[0.05 * t, 0.04 * t]  # keeps moving (a quarter turn in 30 s): no
    # two moments look alike, and the camera, which frames the whole motion, stays close
    viewer = LiveViewer(model)
    url = viewer.start()
    player = threading.Thread(target=viewer.play, args=(t, q), daemon=True)
    player.start()
    browser = PipeBrowser(tmp_path / "live.profile", tmp_path / "chromium.log")
    try:
        browser.call("Page.navigate", session=browser.session, url=url)
        assert viewer.wait_for_viewer(LAUNCH_TIMEOUT), "the page never loaded the scene"
        time.sleep(0.5)  # [s] a few frames after the scene
        first = browser.screenshot(tmp_path / "live_first.png")
        time.sleep(1.5)  # [s] the forearm's tip moves ~0.2 m
        second = browser.screenshot(tmp_path / "live_second.png")
    finally:
        lines = browser.close()
        viewer.close()
        player.join(5.0)
    assert not player.is_alive()
    assert unexpected(lines) == [], "console messages:\n" + "\n".join(lines)
    assert first.shape == (600, 800, 3)
    assert orange_pixels(first) > MIN_ARM_PIXELS and orange_pixels(second) > MIN_ARM_PIXELS
    assert changed_pixels(first, second) > MIN_CHANGED_PIXELS


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# --- robustness: console errors, substitute meshes, third-party corpus, real meshes -----------
@pytest.mark.parametrize("name, files", [("franka_panda/panda.urdf", 10),
                                         ("kuka_iiwa/model.urdf", 8),
                                         ("xarm/xarm6_with_gripper.urdf", 14)])
def test_pybullet_arms_draw_with_substitute_shapes_and_name_them(tmp_path, name, files):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = load_robot(THIRDPARTY / name)
        t = np.linspace(0.0, 1.0, 101)
        q = model.home() + 0.3 * np.sin(np.pi * t)[:, None] * np.ones(model.nq)
        page = write_html(tmp_path / "arm.html", model, t, q)
    substitutes = [str(w.message) for w in caught if issubclass(w.category, MeshFallbackWarning)]
    assert len(substitutes) == files  # every visual mesh file is missing: none is vendored
    img = screenshot(page.as_uri(), tmp_path / "arm.png", 1500)
    assert light_pixels(img) > MIN_ARM_PIXELS / 3  # the substitute boxes are drawn
    dom = page_dom(page.as_uri(), tmp_path / "dom", 800)
    for note in substitutes:
        assert html.escape(note, quote=False) in dom


MIXED_UV_OBJ = """o with_uv
v 0 0 0
v 0.3 0 0
v 0 0.3 0
vt 0 0
vt 1 0
vt 0 1
f 1/1 2/2 3/3
o without_uv
v 0 0 0.3
v 0.3 0 0.3
v 0 0.3 0.3
f 4 5 6
f 1 2 5
f 1 5 4
"""  # two groups, one with texture coordinates: three.js's OBJ loader fails to merge them


def test_obj_meshes_that_threejs_cannot_merge_still_draw(tmp_path):
    (tmp_path / "mixed.obj").write_text(MIXED_UV_OBJ)
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(EMPTY_URDF.replace(
        '<link name="tool"/>',
        '<link name="tool"><visual><geometry><mesh filename="mixed.obj" scale="3 3 3"/>'
        '</geometry><material name="w"><color rgba="1 1 1 1"/></material></visual></link>'))
    model = load_robot(urdf)
    t = np.linspace(0.0, 1.0, 11)
    page = write_html(tmp_path / "obj.html", model, t, np.zeros((11, 1)))
    img = screenshot(page.as_uri(), tmp_path / "obj.png", 800)
    assert light_pixels(img) > MIN_ARM_PIXELS


def test_a_mesh_the_viewer_cannot_draw_is_replaced_and_named(tmp_path):
    """The failure seen on pybullet's Panda, forced: an OBJ sent to three.js's own loader."""
    import meshcat.geometry as mg

    from arbitrary_time.visualization.html import render_html
    from arbitrary_time.visualization.scene import RobotScene, lowered_mesh

    (tmp_path / "mixed.obj").write_text(MIXED_UV_OBJ)
    scene = RobotScene(load_robot("twolink"))
    commands = scene.object_commands()
    broken = lowered_mesh(mg.ObjMeshGeometry.from_file(str(tmp_path / "mixed.obj")),
                          mg.MeshPhongMaterial(color=0xFFFFFF))
    broken["geometries"][0]["type"] = "_meshfile_geometry"
    path = scene.paths[0]
    commands.insert(0, {"type": "set_object", "path": path, "object": broken})
    page = tmp_path / "broken.html"
    page.write_text(render_html(commands + scene.camera_commands(), "broken",
                                scene.fallback_commands()))
    img, lines = console_lines(page.as_uri(), tmp_path / "broken.png", 800)
    assert unexpected(lines, allowed=("mergeBufferGeometries() failed", "replay: set_object",
                                      )) == []
    assert any(f"replay: set_object {path} could not be drawn" in ln for ln in lines)
    assert orange_pixels(img) > MIN_ARM_PIXELS  # every command after it still ran
    dom = page_dom(page.as_uri(), tmp_path / "dom", 800)
    assert f"set_object {path} could not be drawn here" in dom


def test_example_robot_data_meshes_still_draw(tmp_path):
    model = load_robot("ur5")
    t = np.linspace(0.0, 1.0, 11)
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshFallbackWarning)  # every real mesh resolves
        page = write_html(tmp_path / "ur5.html", model, t, np.tile(model.home(), (11, 1)))
    img = screenshot(page.as_uri(), tmp_path / "ur5.png", 3000)
    assert light_pixels(img) > MIN_ARM_PIXELS
