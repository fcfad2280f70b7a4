"""The one atomic writer: content replaced in one rename, and what killed writers left removed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from arbitrary_time.files import atomic_write


def _dead_pid() -> int:
    """The id of a process that has exited (and been reaped)."""
    child = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                           capture_output=True, text=True, check=True)
    return int(child.stdout)


def test_atomic_write_replaces_the_content(tmp_path: Path) -> None:
    target = tmp_path / "report.md"
    target.write_text("old")
    atomic_write(target, "new")
    assert target.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md"]


def test_temporaries_of_killed_writers_are_removed_and_live_ones_kept(tmp_path: Path) -> None:
    """kill -9 between writing the temporary file and the rename leaves it behind; the next
    write of the same file removes it. A live writer's temporary file is left alone.
    """
    target = tmp_path / "report.md"
    dead = tmp_path / f".report.md.{_dead_pid()}.0123abcd.tmp"
    live = tmp_path / f".report.md.{os.getppid()}.89abcdef.tmp"
    other = tmp_path / f".metrics.json.{_dead_pid()}.0123abcd.tmp"
    for leftover in (dead, live, other):
        leftover.write_text("half")
    atomic_write(target, "new")
    assert target.read_text() == "new"
    assert not dead.exists()
    assert live.exists()
    assert other.exists()  # another file's temporaries wait for that file's next write
