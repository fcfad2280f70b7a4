"""The atomic writer and staged folders: replaced in one step, killed writers' leftovers removed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from arbitrary_time.exceptions import OutputError
from arbitrary_time.files import atomic_write, staged_directory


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


def test_staged_directory_publishes_its_files_as_one_unit(tmp_path: Path) -> None:
    target = tmp_path / "out"
    with staged_directory(target) as stage:
        (stage / "a.txt").write_text("one")
        assert not target.exists()  # nothing is visible before the block ends
    assert sorted(p.name for p in target.iterdir()) == [".published", "a.txt"]
    with staged_directory(target) as stage:  # a later unit replaces the whole folder
        (stage / "b.txt").write_text("two")
    assert sorted(p.name for p in target.iterdir()) == [".published", "b.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no staging folder left


def test_staged_directory_that_raises_leaves_the_old_folder_whole(tmp_path: Path) -> None:
    target = tmp_path / "out"
    with staged_directory(target) as stage:
        (stage / "a.txt").write_text("old")
    try:
        with staged_directory(target) as stage:
            (stage / "a.txt").write_text("new, half done")
            raise KeyboardInterrupt
    except KeyboardInterrupt:
        pass
    assert (target / "a.txt").read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_staged_directory_refuses_a_foreign_folder_before_the_work(tmp_path: Path) -> None:
    target = tmp_path / "notes"
    target.mkdir()
    (target / "thesis.tex").write_text("mine")
    ran = []
    with pytest.raises(OutputError, match="thesis.tex"):
        with staged_directory(target, frozenset({"report.md"})):
            ran.append(True)
    assert ran == [] and (target / "thesis.tex").read_text() == "mine"


def test_staged_directory_passes_the_callers_errors_unchanged(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):  # not turned into "cannot save the results"
        with staged_directory(tmp_path / "out"):
            open(tmp_path / "no" / "such" / "input")
    assert list(tmp_path.iterdir()) == []
