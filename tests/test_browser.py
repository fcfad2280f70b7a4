"""Browser tests: headless Debian chromium renders the HTML export and the live viewer.

Chromium runs with WebGL on SwiftShader and all networking sent to a dead proxy
(127.0.0.1:9), so a page that fetched anything from the network would lose it; loopback stays
direct, which the live viewer needs. Each check compares screenshots: the arm's orange link
must be drawn (an empty scene has none), and two moments of the animation must differ.
Needs ``apt-get install -y chromium``; skipped when /usr/bin/chromium is missing.
"""

from __future__ import annotations

import subprocess
import threading
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from arbitrary_time import load_robot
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

    The PNG is kept at ``out``.
    """
    profile = out.with_suffix(".profile")
    run = subprocess.run([str(CHROMIUM), *FLAGS, f"--user-data-dir={profile}",
                          f"--screenshot={out}", f"--virtual-time-budget={budget_ms}", target],
                         capture_output=True, text=True, timeout=LAUNCH_TIMEOUT, check=False)
    assert out.is_file(), f"chromium wrote no screenshot:\n{run.stderr[-2000:]}"
    return matplotlib.image.imread(out)[..., :3]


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


def test_live_viewer_draws_the_arm_and_moves(tmp_path):
    model = load_robot("twolink")
    t = np.linspace(0.0, 60.0, 6001)
    q = model.home() + np.c_[0.5 * t, 0.0 * t]  # keeps turning: no two moments look alike
    viewer = LiveViewer(model)
    url = viewer.start()
    player = threading.Thread(target=viewer.play, args=(t, q), daemon=True)
    player.start()
    try:
        first = screenshot(url, tmp_path / "live_first.png", 1500)
        second = screenshot(url, tmp_path / "live_second.png", 1500)
    finally:
        viewer.close()
        player.join(5.0)
    assert not player.is_alive()
    assert orange_pixels(first) > MIN_ARM_PIXELS and orange_pixels(second) > MIN_ARM_PIXELS
    assert changed_pixels(first, second) > MIN_CHANGED_PIXELS


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path
