"""A new user's first hour, as a test (issue #27's "done when").

The README's Python blocks run as written; one short default run per registered robot; ``check``
and ``run`` on every third-party URDF and on two example-robot-data URDFs loaded by path. Each
must end without a traceback, find every mesh that exists on disk, and warn about every joint
that the run takes beyond its URDF range (summary.json's ``joint_limits`` and a ``warning:``
line name the same joints). The start-up commands must not import what they do not use.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from arbitrary_time.check import visual_meshes
from arbitrary_time.cli import main
from arbitrary_time.model import load_robot
from arbitrary_time.robots import ROBOTS, example_robot_data_share

ROOT = Path(__file__).resolve().parent.parent
THIRDPARTY = sorted((ROOT / "tests" / "urdf_thirdparty").rglob("*.urdf"))
ERD = example_robot_data_share() / "example-robot-data" / "robots"
BY_PATH = [ERD / "so_arm_description" / "urdf" / "so101.urdf",
           ERD / "baxter_description" / "urdf" / "baxter.urdf"]
RUN = ["--duration", "0.1", "--quiet"]


def python_blocks(text: str) -> list[str]:
    """The README's ```python blocks, in order."""
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.M | re.S)


@pytest.mark.slow  # the blocks simulate 10 s and 5 s of the 2-link arm, as written
def test_readme_python_blocks_run_as_written(tmp_path, monkeypatch):
    blocks = python_blocks((ROOT / "README.md").read_text(encoding="utf-8"))
    assert len(blocks) >= 2, "the README's Python API blocks were not found"
    monkeypatch.chdir(tmp_path)  # the first block saves into run/
    namespace: dict = {"__name__": "readme"}
    for block in blocks:  # later blocks use the names of earlier ones, as a reader would
        exec(compile(block, "README.md", "exec"), namespace)
    assert (tmp_path / "run" / "result.npz").is_file()


def _run_and_check_limits(args: list[str], out: Path, capsys) -> str:
    """``atc-sim run ARGS``; every joint beyond its range is named by a warning line."""
    code = main(["run", *args, "--out", str(out), *RUN])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "Traceback" not in captured.err and "internal error" not in captured.err
    summary = json.loads((out / "summary.json").read_text())
    warned = {m.group(1) for m in re.finditer(r"^warning: joint (\S+) left its URDF range",
                                              captured.err, flags=re.M)}
    assert set(summary["joint_limits"]) == warned
    return captured.err


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_default_run_of_every_registered_robot(robot, tmp_path, capsys):
    _run_and_check_limits(["--robot", robot], tmp_path / robot, capsys)


def _check(urdf: Path, capsys) -> str:
    code = main(["check", "--urdf", str(urdf)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "Traceback" not in captured.err and "internal error" not in captured.err
    return captured.out


def _on_disk(filename: str, urdf: Path) -> bool:
    """Whether the mesh exists: ``package://P/rest`` as ``rest`` inside a folder named P under
    the third-party corpus or example-robot-data; a relative path under the URDF's folder.
    """
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        roots = (ROOT / "tests" / "urdf_thirdparty", ERD.parent.parent)
        return any((folder / rest).is_file() for root in roots for folder in root.rglob(package))
    return (urdf.parent / filename.removeprefix("file://")).is_file()


@pytest.mark.parametrize("urdf", THIRDPARTY + BY_PATH,
                         ids=[p.relative_to(p.parents[2]).as_posix()
                              for p in THIRDPARTY + BY_PATH])
def test_check_and_run_every_urdf_by_path(urdf, tmp_path, capsys):
    report = _check(urdf, capsys)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the defects were printed by check
        meshes = visual_meshes(load_robot(urdf))
    missing = [m.filename for m in meshes if m.missing]
    assert ("0 missing" in report) is not missing
    assert not [m for m in missing if _on_disk(m, urdf)], report  # every mesh on disk is found
    if urdf in BY_PATH:
        assert re.search(r"meshes +(\d+) visual mesh files: \1 resolved, 0 missing", report)
    _run_and_check_limits(["--urdf", str(urdf)], tmp_path / "out", capsys)


def test_start_up_commands_import_only_what_they_need():
    """--version, --help and list answer without matplotlib, the paper, the study, tqdm or
    Pinocchio's bindings (their start-up time is measured in benchmarks/bench_cli_start.py).
    """
    heavy = ("matplotlib", "arbitrary_time.paper", "arbitrary_time.study", "tqdm",
             "pinocchio.pinocchio_pywrap_default", "meshcat")
    for argv in (["--version"], ["--help"], ["list"]):
        probe = ("import sys, contextlib, io\n"
                 "from arbitrary_time.cli import main\n"
                 "with contextlib.redirect_stdout(io.StringIO()):\n"
                 "    try:\n"
                 f"        code = main({argv!r})\n"
                 "    except SystemExit as exc:\n"
                 "        code = exc.code\n"
                 f"print(code, [m for m in {heavy!r} if m in sys.modules])")
        done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                              env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=120)
        assert done.stdout.strip() == "0 []", (argv, done.stdout, done.stderr[-2000:])


def test_every_command_is_one_registry_entry():
    """Each ``COMMANDS`` entry builds the subparser named like it (the full parser, as the
    docs see it, and the one-command parser that main builds), listed in the same order.
    """
    import argparse

    from arbitrary_time.cli import COMMANDS, get_argument_parser

    def names(parser: argparse.ArgumentParser) -> list[str]:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        return list(sub.choices)

    assert names(get_argument_parser()) == list(COMMANDS)
    for name in COMMANDS:
        assert names(get_argument_parser([name])) == list(COMMANDS)
