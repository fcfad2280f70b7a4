"""A new user's first hour, as a test (issue #27's "done when").

The README's Python blocks run as written; one short default run per registered robot; ``check``
and ``run`` on every third-party URDF and on two example-robot-data URDFs loaded by path. Each
must end without a traceback, find every mesh that exists on disk, warn about every joint
that the run takes beyond its URDF range (summary.json's ``joint_limits`` and a ``warning:``
line name the same joints) and give every FAIL a cause, in the terminal and in summary.json
(the short runs' claims end before their bounds, a cause read off without a re-run; one
registered robot at its default duration has FAILs whose causes need the ablations' re-runs).
The start-up commands must not import what they do not use.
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
RUN = ["--duration", "0.1"]
#: a claim's verdict in the terminal summary (not an ablation's line, which starts with "- ")
CLAIM_FAIL = re.compile(r"^(?! *- ) +.*\bFAIL\b(.*)$", flags=re.M)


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


def unexplained_fails(summary: dict, printed: str) -> list[str]:
    """Every FAIL of a run without a cause: a claim of summary.json that fails with neither
    a visible cause nor a measured one (label ``not measured`` is none), and a printed
    claim line whose FAIL is not followed by ``: <cause>`` or ``; cause: <label>``.
    """
    def measured(cause: dict | None) -> bool:
        return bool(cause) and cause["label"] != "not measured" and bool(cause["lines"])

    bad = [f"settling {q}" for q, s in summary["settling"].items()
           if s["pass"] is False and not s.get("cause") and not measured(s.get("diagnosis"))]
    bad += [f"theorem {q}" for q, v in summary["theorem"].items()
            if v["pass"] is False and not measured(v.get("cause"))]
    for m in CLAIM_FAIL.finditer(printed):
        rest = m.group(1)
        if not (re.match(r": \w", rest) or re.match(r"; cause: (?!not measured)\w", rest)):
            bad.append(m.group(0).strip())
    return bad


def _run_and_check_limits(args: list[str], out: Path, capsys) -> str:
    """``atc-sim run ARGS``; every joint beyond its range is named by a warning line and
    every FAIL has a cause. Returns the printed summary.
    """
    code = main(["run", *args, "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "Traceback" not in captured.err and "internal error" not in captured.err
    summary = json.loads((out / "summary.json").read_text())
    warned = {m.group(1) for m in re.finditer(r"^warning: joint (\S+) left its URDF range",
                                              captured.err, flags=re.M)}
    assert set(summary["joint_limits"]) == warned
    assert not unexplained_fails(summary, captured.out), captured.out
    return captured.out


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_default_run_of_every_registered_robot(robot, tmp_path, capsys):
    _run_and_check_limits(["--robot", robot, *RUN], tmp_path / robot, capsys)


@pytest.mark.slow  # 10 s of UR3 and each ablation's re-run of it
def test_every_fail_of_a_default_run_has_a_cause(tmp_path, capsys):
    """A registered robot with its defaults, whose claims FAIL (s_ec from t = 0 and under
    the theorem's premise): each names its cause, in the terminal and in summary.json.
    """
    printed = _run_and_check_limits(["--robot", "ur3"], tmp_path / "ur3", capsys)
    assert CLAIM_FAIL.search(printed), printed  # there are FAILs to explain


def test_no_ablations_still_gives_the_visible_cause(tmp_path, capsys):
    """A run shorter than its bounds: each claim fails before its bound, a cause read off
    the run without any re-run, so ``--no-ablations`` keeps it.
    """
    out = tmp_path / "short"
    printed = _run_and_check_limits(["--robot", "twolink", "--duration", "0.5",
                                     "--no-ablations"], out, capsys)
    summary = json.loads((out / "summary.json").read_text())
    failing = {q: s for q, s in summary["settling"].items() if s["pass"] is False}
    assert set(failing) >= {"e1", "s_ec"}, summary["settling"]  # bounds 3 s and 1.007 s
    for s in failing.values():
        assert re.fullmatch(r"the run ends at 0\.4\d\d s, before the bound \d\.\d{3} s",
                            s["cause"][0]), s
        assert s["diagnosis"]["label"] == "premise" and not s["diagnosis"]["ablations"]
    assert len(re.findall(r"the run ends before it: the run ends at 0\.4\d\d s", printed)) \
        == len(failing), printed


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
    _run_and_check_limits(["--urdf", str(urdf), *RUN], tmp_path / "out", capsys)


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
