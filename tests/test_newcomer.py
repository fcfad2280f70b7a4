"""Unit tests of issue #27's pieces: actuation from <transmission>, joint units and ranges,
package:// resolution, export labels, t_end, plot and load_result.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import arbitrary_time as at
from arbitrary_time.exceptions import ModelLoadError, URDFDefectWarning, URDFValidationError
from arbitrary_time.joint_ranges import (
    START_MARGIN,
    clip_into_ranges,
    default_start,
    excursions,
    joint_ranges,
    start_offset,
)
from arbitrary_time.meshes import package_dir_hint, resolve_mesh
from arbitrary_time.signal_info import describe_signals

PANDA = Path(__file__).parent / "urdf_thirdparty" / "pybullet" / "franka_panda" / "panda.urdf"
CARTPOLE = Path(__file__).parent / "urdf_thirdparty" / "pybullet" / "cartpole.urdf"
LINK = ('<link name="{n}"><inertial><origin xyz="0 0 -0.5"/><mass value="1"/>'
        '<inertia ixx="0.08" iyy="0.08" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>')


def acrobot(world: bool = True, transmissions: tuple[str, ...] = ("elbow",)) -> str:
    """A two-joint pendulum hung from ``world``, driven where ``transmissions`` say."""
    trans = "".join(f'<transmission name="t_{j}"><type>transmission_interface/SimpleTransmission'
                    f'</type><joint name="{j}"/><actuator name="m_{j}"/></transmission>'
                    for j in transmissions)
    base = '<link name="world"/>' if world else ""
    return (f'<robot name="acrobot">{base}'
            f'{LINK.format(n="upper")}{LINK.format(n="lower")}'
            '<joint name="shoulder" type="continuous"><parent link="world"/>'
            '<child link="upper"/><axis xyz="0 1 0"/></joint>'
            '<joint name="elbow" type="continuous"><parent link="upper"/><child link="lower"/>'
            '<origin xyz="0 0 -1"/><axis xyz="0 1 0"/></joint>'
            f'{trans}</robot>')


# --- actuation ---------------------------------------------------------------------------------
def test_a_joint_without_transmission_is_warned_about_and_refused_when_strict():
    with pytest.warns(URDFDefectWarning, match="'shoulder' have no <transmission>.*--lock"):
        model = at.load_robot(acrobot())
    assert model.actuation == "partial" and model.undriven_joints == ("shoulder",)
    with pytest.raises(ModelLoadError, match="needs full actuation"):
        at.load_robot(acrobot(), strict=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error", URDFDefectWarning)  # locked: nothing left undriven
        locked = at.load_robot(acrobot(), lock=["shoulder"])
    assert locked.nv == 1 and locked.actuation == "transmission"


def test_actuation_is_transmission_assumed_or_from_a_model():
    assert at.load_robot(acrobot(transmissions=("shoulder", "elbow"))).actuation == \
        "transmission"
    assert at.load_robot(acrobot(transmissions=())).actuation == "assumed"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", URDFDefectWarning)  # its welded slide bar
        assert at.load_robot(str(CARTPOLE)).actuation == "assumed"  # no <transmission> at all
    assert at.load_robot(at.load_robot("twolink").model).actuation == "model"


def test_a_missing_world_link_says_to_add_it():
    with pytest.raises(URDFValidationError, match='add <link name="world"/>'):
        at.load_robot(acrobot(world=False))


# --- joint units and ranges --------------------------------------------------------------------
@pytest.fixture(scope="module")
def panda_fingers():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", URDFDefectWarning)
        return at.load_robot(str(PANDA), lock=[])


def test_prismatic_offset_is_the_same_share_of_its_range(panda_fingers):
    finger = next(j for j in joint_ranges(panda_fingers) if j.kind == "prismatic")
    delta = start_offset(panda_fingers, 0.2)
    assert delta[finger.v_index] == pytest.approx(0.2 * (finger.upper - finger.lower)
                                                  / (2 * math.pi), rel=1e-15)
    rotating = [j.v_index for j in joint_ranges(panda_fingers) if j.kind != "prismatic"]
    assert np.all(delta[rotating] == 0.2)


def test_the_default_start_is_inside_every_range(panda_fingers):
    q = default_start(panda_fingers, panda_fingers.upper_limit.copy(), 0.2)  # from the limits
    for j in joint_ranges(panda_fingers):
        if j.bounded:
            margin = START_MARGIN * (j.upper - j.lower)
            assert j.lower + margin - 1e-12 <= q[j.q_index] <= j.upper - margin + 1e-12
    inside = panda_fingers.home()
    assert np.array_equal(clip_into_ranges(panda_fingers, inside), inside)


def test_excursions_name_the_joint_and_how_far(panda_fingers):
    q = np.tile(panda_fingers.home(), (5, 1))
    finger = next(j for j in joint_ranges(panda_fingers) if j.kind == "prismatic")
    q[3, finger.q_index] = finger.upper + 0.01
    found = excursions(panda_fingers, q)
    assert list(found) == [finger.name]
    assert found[finger.name]["beyond"] == pytest.approx(0.01)
    assert found[finger.name]["first_t_index"] == 3 and found[finger.name]["unit"] == "m"
    assert excursions(panda_fingers, q[:3]) == {}


def test_unbounded_joints_have_no_range(panda_fingers):
    pendulum = at.load_robot("double_pendulum")  # lower = upper = 0: no range given
    assert not any(j.bounded for j in joint_ranges(pendulum))
    q = np.full((3, pendulum.nq), 5.0)
    assert excursions(pendulum, q) == {}


# --- package:// --------------------------------------------------------------------------------
def test_package_found_by_its_package_xml_above_the_urdf(tmp_path):
    root = tmp_path / "ws" / "src" / "my_arm_pkg"
    (root / "urdf").mkdir(parents=True)
    (root / "meshes").mkdir()
    (root / "package.xml").write_text("<package><name>my_arm</name></package>")
    (root / "meshes" / "base.stl").write_bytes(b"solid")
    found = resolve_mesh("package://my_arm/meshes/base.stl", root / "urdf", [])
    assert found.path == (root / "meshes" / "base.stl").resolve()
    assert resolve_mesh("package://other/meshes/base.stl", root / "urdf", []).missing


def test_package_found_on_ros_package_path(tmp_path, monkeypatch):
    (tmp_path / "pkgs" / "arm" / "m").mkdir(parents=True)
    (tmp_path / "pkgs" / "arm" / "m" / "a.stl").write_bytes(b"solid")
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "pkgs"))
    assert not resolve_mesh("package://arm/m/a.stl", None, []).missing


def test_a_missing_mesh_says_which_package_dir_to_try():
    assert "--package-dir <the folder that contains xarm_description/>" in \
        package_dir_hint("package://xarm_description/meshes/a.stl", None)


# --- results -----------------------------------------------------------------------------------
def test_cartesian_signals_are_labelled_xyz_with_units():
    model = at.load_robot("twolink")
    info = describe_signals(model, {"f_hat": np.zeros((2, 3)), "x_tool": np.zeros((2, 3)),
                                    "dx_r": np.zeros((2, 3))})
    assert info["f_hat"]["columns"] == ["x", "y", "z"] and info["f_hat"]["units"] == ["N"] * 3
    assert info["x_tool"]["units"] == ["m"] * 3 and info["dx_r"]["units"] == ["m/s"] * 3
    wrench = describe_signals(model, {"f_hat": np.zeros((2, 6))})["f_hat"]
    assert wrench["columns"][3:] == ["mx", "my", "mz"] and wrench["units"][3] == "N m"


def test_t_end_plot_and_load_result(tmp_path):
    result = at.simulate(at.SimulationConfig(duration=0.05))
    assert result.t_end == pytest.approx(0.05, abs=1e-12)  # the time reached
    assert result.t[-1] == pytest.approx(0.049)  # the last sample, one record interval before
    figure = result.plot()
    assert figure.axes and figure.__class__.__name__ == "Figure"
    result.save(tmp_path / "run")
    assert np.array_equal(at.load_result(tmp_path / "run")["q"], result["q"])
