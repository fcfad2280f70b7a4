"""Browser visualization of recorded runs: live replay on loopback and single-file HTML export.

``replay_live`` serves the meshcat viewer from a server bound to 127.0.0.1 (or ::1) only;
``write_html`` writes one self-contained page that plays offline.
"""

from __future__ import annotations

import warnings

with warnings.catch_warnings():  # meshcat's server module imports a deprecated pyzmq shim
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat  # noqa: F401

from .html import replay_html, write_html  # noqa: E402
from .live import LiveViewer, replay_live  # noqa: E402
from .scene import RobotScene  # noqa: E402

__all__ = ["LiveViewer", "RobotScene", "replay_html", "replay_live", "write_html"]
