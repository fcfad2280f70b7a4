"""Where the running code came from: its git revision, for checkouts and installed wheels alike.

A source checkout (an editable install, or ``PYTHONPATH`` on a clone) is asked directly with
``git rev-parse HEAD``. A built wheel carries ``_build_info.json``, written at build time by
the project's hatch build hook (``hatch_build.py``) with the revision of the tree it was built
from. When neither exists (e.g. a wheel built from an sdist without git), the revision is
``None`` and :func:`describe_revision` says plainly that it is unknown.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

from .exceptions import ArbitraryTimeError
from .files import read_text_bounded

BUILD_INFO = "_build_info.json"
MAX_BUILD_INFO = 2**16  # [bytes]


def _git(root: Path, *args: str) -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                             timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def checkout_revision(root: Path) -> dict[str, Any] | None:
    """``{"git_revision", "dirty"}`` of the git checkout at ``root``, or None if it is none."""
    if not (root / ".git").exists():
        return None
    revision = _git(root, "rev-parse", "HEAD")
    if not revision:
        return None
    status = _git(root, "status", "--porcelain", "--untracked-files=no")
    return {"git_revision": revision, "dirty": None if status is None else bool(status)}


def package_folder() -> Path:
    """The installed package's folder (where the build hook writes :data:`BUILD_INFO`)."""
    return Path(__file__).resolve().parent


def provenance() -> dict[str, Any]:
    """The running code's revision: ``git_revision`` (or None), ``dirty`` and ``source``.

    ``source`` is ``"checkout"`` (read from git now), ``"build"`` (recorded when the wheel was
    built) or ``"unknown"``.
    """
    live = checkout_revision(package_folder().parent)
    if live is not None:
        return {**live, "source": "checkout"}
    try:
        text = read_text_bounded(package_folder() / BUILD_INFO, MAX_BUILD_INFO, BUILD_INFO)
        recorded = json.loads(text)
    except (ArbitraryTimeError, ValueError):
        recorded = {}
    if isinstance(recorded, dict) and isinstance(recorded.get("git_revision"), str):
        return {"git_revision": recorded["git_revision"], "dirty": recorded.get("dirty"),
                "source": "build"}
    return {"git_revision": None, "dirty": None, "source": "unknown"}


def git_revision() -> str | None:
    """The running code's git revision (checkout or build record), or None when unknown."""
    return provenance()["git_revision"]


def describe_revision(info: dict[str, Any] | None) -> str:
    """One phrase for reports, e.g. ``git revision `abc…` (installed build)`` or ``unknown``."""
    if not info or not info.get("git_revision"):
        return ("git revision unknown (neither a git checkout nor a wheel with a build "
                "record)")
    where = {"checkout": "source checkout", "build": "recorded when the package was built"}
    note = where.get(info.get("source", ""), "")
    if info.get("dirty"):
        note += ", with uncommitted changes"
    return f"git revision `{info['git_revision']}`" + (f" ({note})" if note else "")
