"""Third-party URDFs: pybullet_data's twelve arm-like robots (tests/urdf_thirdparty/pybullet/).

For each file: it loads (defects only, no error) with exactly the defects listed in ``DEFECTS``;
``atc-sim check`` passes its dynamics identities and its forward-kinematics cross-check against
yourdfpy (mimic joints included) and lists those defects; ``strict=True`` refuses exactly the
files with defects and ``repair_inertia=True`` leaves none; a 2 s default run settles the force
error inside its band and e1 inside its band (the bands and bounds of ``atc-sim run``'s summary).
The xArm 6's light wrist (0.11 kg, 5e-5 kg m^2) is thrown out of the e1 band by the default
joint-spring wall and does not settle within 2 s: marked as an expected failure, measured, not
hidden.
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import arbitrary_time as at
from arbitrary_time.check import check_robot, format_report
from arbitrary_time.cli import main
from arbitrary_time.config import SimulationConfig
from arbitrary_time.exceptions import URDFDefectWarning, URDFValidationError
from arbitrary_time.metrics import summarize
from arbitrary_time.results import SimulationResult
from arbitrary_time.simulation import robot_from_metadata

CORPUS = Path(__file__).parent / "urdf_thirdparty" / "pybullet"

TRIANGLE_XARM = [("link2", "triangle"), ("link3", "triangle")]
DEFECTS: dict[str, list[tuple[str, str]]] = {
    "kuka_iiwa/model.urdf": [("lbr_iiwa_link_0", "massless_inertia")],
    "kuka_iiwa/model_for_sdf.urdf": [],
    "kuka_iiwa/model_free_base.urdf": [],
    "kuka_iiwa/model_vr_limits.urdf": [("lbr_iiwa_link_0", "massless_inertia")],
    "franka_panda/panda.urdf": [("panda_link8", "massless_inertia"),
                                ("panda_grasptarget", "massless_inertia")],
    "xarm/xarm6_robot.urdf": TRIANGLE_XARM,
    "xarm/xarm6_robot_white.urdf": TRIANGLE_XARM,
    "xarm/xarm6_with_gripper.urdf": TRIANGLE_XARM,
    "TwoJointRobot_w_fixedJoints.urdf": [("link_1", "triangle"), ("link_2", "triangle")],
    "TwoJointRobot_wo_fixedJoints.urdf": [("link_1", "triangle"), ("link_2", "triangle")],
    "pendulum5.urdf": [],
    "cartpole.urdf": [("slideBar", "massless_inertia")],
}
SLOW_E1 = {"xarm/xarm6_robot.urdf", "xarm/xarm6_robot_white.urdf",
           "xarm/xarm6_with_gripper.urdf"}


def load(name: str, **kwargs) -> at.RobotModel:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", URDFDefectWarning)
        return at.load_robot(CORPUS / name, **kwargs)


def test_the_corpus_is_every_vendored_file() -> None:
    assert {str(p.relative_to(CORPUS)) for p in CORPUS.rglob("*.urdf")} == set(DEFECTS)
    assert (CORPUS / "LICENSE.txt").read_text().count("zlib") >= 1


@pytest.mark.parametrize("name", sorted(DEFECTS))
def test_check_passes_and_lists_the_defects(name: str) -> None:
    robot = load(name)
    assert [(d.link, d.kind) for d in robot.defects] == DEFECTS[name]
    report = check_robot(robot, samples=3)
    assert report.passed, report.reason
    assert report.identity("kinematics").value < 1e-9
    text = format_report(report)
    assert f"defects  {len(DEFECTS[name])}" in text
    for defect in robot.defects:
        assert str(defect) in text


@pytest.mark.parametrize("name", sorted(DEFECTS))
def test_strict_refuses_exactly_the_files_with_defects(name: str) -> None:
    if DEFECTS[name]:
        with pytest.raises(URDFValidationError, match="strict mode refuses") as info:
            at.load_robot(CORPUS / name, strict=True)
        assert info.value.element == DEFECTS[name][0][0]
    else:
        assert at.load_robot(CORPUS / name, strict=True).defects == ()


@pytest.mark.parametrize("name", sorted(n for n, d in DEFECTS.items() if d))
def test_repair_leaves_no_defect(name: str) -> None:
    robot = at.load_robot(CORPUS / name, repair_inertia=True, strict=True)
    assert sorted(r.link for r in robot.repairs) == sorted(link for link, _ in DEFECTS[name])
    for repair in robot.repairs:
        a, b, c = repair.moments_after
        assert a >= 0 and a + b >= c * (1 - 1e-12)
    assert check_robot(robot, samples=2).passed


def _default_run(name: str) -> dict:
    result = at.simulate(SimulationConfig(robot=str(CORPUS / name), duration=2.0),
                         model=load(name))
    return summarize(result)["settling"]


@pytest.mark.parametrize("name", sorted(DEFECTS))
def test_default_run_settles_the_force_error_and_e1(name: str) -> None:
    settling = _default_run(name)
    force = settling["force_error"]
    assert force["measured_s"] is not None and force["pass"], force
    e1 = settling["e1"]
    if name in SLOW_E1:
        assert not e1["pass"]  # the known failure, still measured
        pytest.xfail(f"e1 does not settle in 2 s (measured {e1['measured_s']}): the light "
                     "wrist joint is thrown out of the band by the joint-spring wall")
    assert e1["measured_s"] is not None and e1["pass"], e1
    assert e1["measured_s"] < 2.0 and np.isfinite(e1["bound_s"])


def test_cli_run_prints_each_defect_once_and_records_it(tmp_path: Path) -> None:
    urdf = CORPUS / "kuka_iiwa" / "model.urdf"
    out = tmp_path / "kuka"
    run = subprocess.run([sys.executable, "-m", "arbitrary_time", "--urdf", str(urdf),
                          "--duration", "0.05", "--out", str(out), "--quiet"],
                         capture_output=True, text=True, timeout=300, check=False)
    assert run.returncode == 0, run.stderr
    lines = [line for line in run.stderr.splitlines() if "URDF defect:" in line]
    assert lines == [f"warning: URDF defect: {urdf.resolve()}, link 'lbr_iiwa_link_0', line 63: "
                     "mass is 0 but the inertia tensor is not zero; no effect: the link is "
                     "welded to the root and never moves"]
    assert "warning: 1 URDF defect(s) simulated as written: --repair-inertia makes them " \
        "consistent (smallest change), --strict refuses them" in run.stderr.splitlines()
    assert "Warning" not in run.stderr and "warnings.warn" not in run.stderr
    meta = json.loads((out / "metadata.json").read_text())
    assert [d["link"] for d in meta["robot"]["defects"]] == ["lbr_iiwa_link_0"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["urdf_defects"] == [lines[0].removeprefix("warning: URDF defect: ")]
    assert main(["--urdf", str(urdf), "--strict", "--duration", "0.05",
                 "--out", str(tmp_path / "strict"), "--quiet"]) == 3
    assert main(["check", "--urdf", str(urdf), "--strict"]) == 3


def test_repaired_run_replays_without_flags(tmp_path: Path, capsys) -> None:
    urdf = CORPUS / "xarm" / "xarm6_robot.urdf"
    out = tmp_path / "xarm"
    assert main(["--urdf", str(urdf), "--repair-inertia", "--strict", "--duration", "0.05",
                 "--out", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "repaired the inertia of 2 link(s)" in err and "link3" in err and "triangle" in err
    assert "URDF defect" not in err  # repaired, so not warned about
    result = SimulationResult.load(out)
    assert [r["link"] for r in result.metadata["robot"]["repairs"]] == ["link2", "link3"]
    replayed = robot_from_metadata(result.metadata)
    simulated = at.load_robot(urdf, repair_inertia=True)
    q = simulated.home()
    assert np.array_equal(replayed.terms(q, q).M, simulated.terms(q, q).M)
    assert not np.array_equal(load("xarm/xarm6_robot.urdf").terms(q, q).M, simulated.terms(q, q).M)
    assert main(["replay", str(out), "--html", str(tmp_path / "xarm.html")]) == 0
    err = capsys.readouterr().err
    assert "drawing a box instead" in err  # the vendored corpus has no meshes
