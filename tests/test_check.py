"""The dynamics doctor: check_robot's report, its text form, mesh resolution and require_pass."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from arbitrary_time.check import (
    IDENTITIES,
    CheckReport,
    check_robot,
    format_report,
    require_pass,
    resolve_mesh,
)
from arbitrary_time.exceptions import EXIT_CHECK_FAILED, CheckFailed, ParameterError
from arbitrary_time.model import RobotModel, load_robot
from arbitrary_time.robots import project_robots_dir

KEYS = [ident.key for ident in IDENTITIES]


@pytest.fixture(scope="module")
def twolink_report() -> CheckReport:
    """The report of the Set A arm (default samples and seed)."""
    return check_robot(load_robot("twolink"))


def with_value(report: CheckReport, key: str, value: float) -> CheckReport:
    """A copy of the report whose identity ``key`` measured ``value``."""
    identities = tuple(dataclasses.replace(c, value=value) if c.key == key else c
                       for c in report.identities)
    return dataclasses.replace(report, identities=identities)


# --- passing robots -----------------------------------------------------------------------------
def test_twolink_report(twolink_report: CheckReport) -> None:
    report = twolink_report
    assert report.passed and report.reason == "" and report.failures == ()
    assert report.name == "twolink"
    assert report.joints == (("joint1", "revolute"), ("joint2", "revolute"))
    assert (report.nq, report.nv, report.locked_joints) == (2, 2, ())
    assert report.total_mass == pytest.approx(2.0, abs=1e-12)
    assert report.meshes == ()  # cylinders only
    assert [c.key for c in report.identities] == KEYS
    require_pass(report)


def test_panda_report(panda: RobotModel) -> None:
    report = check_robot(panda, samples=3, seed=7)
    assert report.passed, report.reason
    assert report.nv == 7 and len(report.joints) == 7
    assert set(report.locked_joints) == {"panda_finger_joint1", "panda_finger_joint2"}
    assert report.meshes and report.missing_meshes == ()
    assert all(m.path is not None and m.path.is_file() for m in report.meshes)


def test_report_is_deterministic(twolink: RobotModel) -> None:
    assert check_robot(twolink, seed=3) == check_robot(twolink, seed=3)


@pytest.mark.parametrize("samples", [0, -1, 2.5])
def test_samples_must_be_a_positive_integer(twolink: RobotModel, samples: object) -> None:
    with pytest.raises(ParameterError, match="samples"):
        check_robot(twolink, samples=samples)  # type: ignore[arg-type]


def test_format_report_lines(twolink_report: CheckReport) -> None:
    text = format_report(twolink_report)
    lines = text.splitlines()
    assert lines[0] == "robot    twolink (source: twolink)"
    assert f"URDF     {twolink_report.urdf_path}" in lines
    assert "sizes    nq = 2, nv = 2" in lines
    assert "locked   none" in lines
    assert "mass     2 kg" in lines
    assert "meshes   0 visual mesh files: 0 resolved, 0 missing" in lines
    assert any(line.split()[-3:] == ["1", "joint1", "revolute"] for line in lines)
    assert any(line.split()[-3:] == ["2", "joint2", "revolute"] for line in lines)
    for check in twolink_report.identities:
        row = next(line for line in lines if line.strip().startswith(check.name))
        assert row.endswith("PASS") and check.criterion in row
    assert lines[-1] == "check: PASS"


# --- failing identities -----------------------------------------------------------------------
@pytest.mark.parametrize("key, value", [("symmetry", 1e-3), ("passivity", float("nan")),
                                        ("positive_definite", -0.5)])
def test_require_pass_raises_on_a_failing_identity(twolink_report: CheckReport, key: str,
                                                   value: float) -> None:
    report = with_value(twolink_report, key, value)
    failed = report.identity(key)
    assert not report.passed and report.failures == (failed,)
    with pytest.raises(CheckFailed) as info:
        require_pass(report)
    assert failed.name in info.value.what and "\n" not in str(info.value)
    assert info.value.where == str(report.urdf_path)
    assert info.value.exit_code == EXIT_CHECK_FAILED
    lines = format_report(report).splitlines()
    assert lines[-1] == f"check: FAIL ({report.reason})"
    assert next(line for line in lines if line.strip().startswith(failed.name)).endswith("FAIL")


def test_wrong_coriolis_matrix_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    model = load_robot("twolink")
    compute = model.compute_mcg

    def transposed_c(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
        M, C, G = compute(q, v)
        return M, C.T, G

    monkeypatch.setattr(model, "compute_mcg", transposed_c)
    report = check_robot(model)
    # C^T still satisfies Mdot = C + C^T, but C^T v + G is not the bias torque.
    assert report.identity("passivity").passed
    assert [c.key for c in report.failures] == ["bias"]
    with pytest.raises(CheckFailed, match="C v \\+ G"):
        require_pass(report)


# --- meshes -------------------------------------------------------------------------------------
def write_arm_with_meshes(folder: Path, link1_mesh: str, link2_mesh: str) -> Path:
    """twolink.urdf with its two cylinders replaced by the given mesh file names."""
    text = (project_robots_dir() / "twolink.urdf").read_text()
    cylinder = '<cylinder radius="0.03" length="1.0"/>'
    assert text.count(cylinder) == 2
    text = text.replace(cylinder, f'<mesh filename="{link1_mesh}"/>', 1)
    text = text.replace(cylinder, f'<mesh filename="{link2_mesh}"/>', 1)
    path = folder / "meshy.urdf"
    path.write_text(text)
    return path


def test_missing_mesh_is_listed_but_does_not_fail(tmp_path: Path) -> None:
    (tmp_path / "pkg" / "meshes").mkdir(parents=True)
    present = tmp_path / "pkg" / "meshes" / "link2.stl"
    present.write_text("solid empty\nendsolid empty\n")
    path = write_arm_with_meshes(tmp_path, "meshes/absent.stl", "package://pkg/meshes/link2.stl")
    report = check_robot(load_robot(path), samples=2)
    assert report.passed
    assert [m.filename for m in report.meshes] == ["meshes/absent.stl",
                                                  "package://pkg/meshes/link2.stl"]
    assert report.meshes[1].path == present
    (missing,) = report.missing_meshes
    assert missing.candidates[0] == tmp_path / "meshes" / "absent.stl"  # the URDF's folder first
    lines = format_report(report).splitlines()
    assert "meshes   2 visual mesh files: 1 resolved, 1 missing" in lines
    assert any("missing meshes/absent.stl" in line and str(tmp_path) in line for line in lines)
    assert lines[-1] == "check: PASS"


def test_resolve_mesh_forms(tmp_path: Path) -> None:
    mesh = tmp_path / "share" / "robot_pkg" / "m.dae"
    mesh.parent.mkdir(parents=True)
    mesh.write_text("")
    urdf_dir = tmp_path / "share" / "robot_pkg"
    dirs = [tmp_path / "elsewhere", tmp_path / "share"]
    assert resolve_mesh("package://robot_pkg/m.dae", urdf_dir, dirs).path == mesh
    assert resolve_mesh("m.dae", urdf_dir, dirs).path == mesh
    assert resolve_mesh(str(mesh), tmp_path / "other", dirs).path == mesh
    assert resolve_mesh(f"file://{mesh}", tmp_path / "other", dirs).path == mesh
    absent = resolve_mesh("package://robot_pkg/none.dae", urdf_dir, dirs)
    assert absent.missing and absent.candidates == tuple(d / "robot_pkg/none.dae" for d in dirs)
    remote = resolve_mesh("https://example.org/m.dae", urdf_dir, dirs)
    assert remote.missing and remote.candidates == ()


def test_kinematics_cross_check_catches_a_wrong_model(tmp_path):
    """Pinocchio's model of one URDF against yourdfpy reading a URDF whose elbow sits 10 cm
    further out: the link frames disagree by 0.1 m, far above the 1e-9 limit.
    """
    model = load_robot("twolink")
    text = model.urdf_path.read_text().replace('<origin xyz="1.0 0 0" rpy="0 0 0"/>',
                                               '<origin xyz="1.1 0 0" rpy="0 0 0"/>', 1)
    model.urdf_text = text  # what yourdfpy reads; Pinocchio's model is unchanged
    report = check_robot(model)
    assert report.identity("kinematics").value > 0.09
    assert not report.passed
