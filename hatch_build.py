"""Hatch build hook: record the git revision of the tree a wheel is built from.

It writes ``arbitrary_time/_build_info.json`` into the wheel (and into nothing else; the source
tree is left untouched), so that an installed copy, which has no ``.git``, still reports the
revision it came from (``arbitrary_time.provenance``). A build from a tree without git records
``null``, and the package then reports the revision as unknown.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import tempfile
from pathlib import Path

from hatchling.builders.hooks.plugin.interface import BuildHookInterface


def _git(root: str, *args: str) -> str | None:
    try:
        out = subprocess.run(["git", "-C", root, *args], capture_output=True, text=True,
                             timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


class BuildInfoHook(BuildHookInterface):
    """Adds ``arbitrary_time/_build_info.json`` with the revision to standard wheels."""

    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict) -> None:
        """Write the record to a temporary folder and force-include it in the wheel."""
        if self.target_name != "wheel" or version == "editable":
            return  # an editable install reads the live checkout instead
        revision = _git(self.root, "rev-parse", "HEAD")
        status = _git(self.root, "status", "--porcelain", "--untracked-files=no")
        record = {"git_revision": revision,
                  "dirty": None if revision is None or status is None else bool(status)}
        self._tmp = tempfile.mkdtemp(prefix="atc-build-info-")
        path = Path(self._tmp) / "_build_info.json"
        path.write_text(json.dumps(record) + "\n", encoding="utf-8")
        build_data["force_include"][str(path)] = "arbitrary_time/_build_info.json"

    def finalize(self, version: str, build_data: dict, artifact_path: str) -> None:
        """Remove the temporary folder."""
        tmp = getattr(self, "_tmp", None)
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
