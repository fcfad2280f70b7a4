"""URDF pre-parse validation: every file of tests/urdf_corpus/ is refused with a typed error.

Each corpus file is a small arm with one fault, named after it. ``EXPECTED`` holds, per file,
the link or joint the error must name ("" for file- and XML-level faults), a fragment of the
reason, and a fragment of the source line the error must point at (None: no line applies).
The files in ``DEFECTS`` hold a *defect* (physically inconsistent but simulable): they load by
default with that defect listed once, and ``strict=True`` refuses them with the same link, reason
and line; every other file is an *error*, refused in both modes. The file-size, element-count
and attribute-count limits are tested on files generated at run time into tmp_path; registered
robots must pass without defects.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

from arbitrary_time.exceptions import ModelLoadError, URDFDefectWarning, URDFValidationError
from arbitrary_time.model import load_robot
from arbitrary_time.robots import ROBOTS, resolve_robot
from arbitrary_time.urdf_validation import (
    MAX_ATTRIBUTES,
    MAX_ELEMENTS,
    MAX_FILE_BYTES,
    validate_urdf,
)

CORPUS = Path(__file__).parent / "urdf_corpus"
HANG_GUARD_S = 10.0

EXPECTED: dict[str, tuple[str, str, str | None]] = {
    # file and XML
    "empty.urdf": ("", "file is empty", None),
    "whitespace_only.urdf": ("", "file is empty", None),
    "not_utf8.urdf": ("", "not UTF-8", "<!-- caf"),
    "not_xml.urdf": ("", "malformed XML", "This is not a URDF"),
    "truncated.urdf": ("", "malformed XML", 'type="revol'),
    "unclosed_tag.urdf": ("", "malformed XML: mismatched tag", "</robot>"),
    "nul_byte.urdf": ("", "malformed XML", '<link name="tool"/>'),
    "billion_laughs.urdf": ("", "ENTITY 'lol0'", "<!ENTITY lol0"),
    "external_entity.urdf": ("", "ENTITY 'xxe'", "<!ENTITY xxe"),
    "external_dtd.urdf": ("", "external DTD", "<!DOCTYPE robot SYSTEM"),
    "attlist_default.urdf": ("", "DTD declarations are refused", "<!ATTLIST"),
    "deep_nesting.urdf": ("", "nested more than 64", "<g><g>"),
    # structure
    "wrong_root.urdf": ("", "expected <robot>", "<model"),
    "robot_without_name.urdf": ("", "<robot> has no name", "<robot>"),
    "duplicate_material_names.urdf": ("", "duplicate material name 'grey'",
                                      '<material name="grey">'),
    "no_links.urdf": ("", "no <link>", "<robot"),
    "link_without_name.urdf": ("", "<link> has no name", "<link/>"),
    "joint_without_name.urdf": ("", "<joint> has no name", '<joint type="fixed">'),
    "duplicate_link_names.urdf": ("link2", "duplicate link name", '<link name="link2"/>'),
    "duplicate_joint_names.urdf": ("joint1", "duplicate joint name", '<joint name="joint1"'),
    "unknown_joint_type.urdf": ("joint2", "unknown joint type 'hinge'", 'type="hinge"'),
    "joint_without_type.urdf": ("joint2", "no type attribute", '<joint name="joint2">'),
    "floating_joint.urdf": ("joint1", "fixed-base arms", 'type="floating"'),
    "missing_parent.urdf": ("joint2", "no <parent>", '<joint name="joint2"'),
    "missing_child.urdf": ("joint2", "no <child>", '<joint name="joint2"'),
    "parent_without_link.urdf": ("joint2", "<parent> has no link", "<parent/>"),
    "parent_link_unknown.urdf": ("joint2", "parent link 'lnk1' is not defined", "lnk1"),
    "child_link_unknown.urdf": ("joint2", "child link 'link3' is not defined", "link3"),
    "two_parent_joints.urdf": ("tool_joint", "already the child of joint 'joint1'",
                               '<joint name="tool_joint"'),
    "self_loop.urdf": ("joint2", "to itself", '<joint name="joint2"'),
    "cycle.urdf": ("joint2", "cycle", '<joint name="joint2"'),
    "two_roots.urdf": ("orphan", "2 root links", '<link name="orphan"/>'),
    "missing_limit_revolute.urdf": ("joint1", "revolute joint has no <limit>",
                                    '<joint name="joint1"'),
    "missing_limit_prismatic.urdf": ("joint2", "prismatic joint has no <limit>",
                                     'type="prismatic"'),
    "limit_without_effort.urdf": ("joint2", "no effort", "<limit"),
    "limit_lower_above_upper.urdf": ("joint2", "lower 1 is above upper -1", 'lower="1"'),
    "negative_effort.urdf": ("joint2", "effort is negative", 'effort="-100"'),
    # numbers
    "missing_mass_element.urdf": ("link1", "no <mass>", "<inertial>"),
    "missing_mass_value.urdf": ("link1", "<mass> has no value", "<mass/>"),
    "missing_inertia_element.urdf": ("link2", "no <inertia>", "<inertial>"),
    "missing_inertia_values.urdf": ("link2", "no izz", "<inertia"),
    "nan_mass.urdf": ("link1", "'nan' is not a finite number", 'value="nan"'),
    "text_mass.urdf": ("link1", "'abc' is not a finite number", 'value="abc"'),
    "xacro_expression_mass.urdf": ("link1", "'${m1}' is not a finite number", "${m1}"),
    "trailing_space_mass.urdf": ("link2", "'1 ' is not a finite number", 'value="1 "'),
    "comma_decimal_mass.urdf": ("link2", "'1,5' is not a finite number", 'value="1,5"'),
    "inf_inertia.urdf": ("link2", "'inf' is not a finite number", 'ixx="inf"'),
    "overflow_inertia.urdf": ("link2", "'1e999' is not a finite number", 'iyy="1e999"'),
    "huge_mass.urdf": ("link1", "implausibly large", 'value="1e300"'),
    "huge_origin.urdf": ("joint2", "implausibly large", 'xyz="1e3 0 0"'),
    "tab_in_inertial_origin.urdf": ("link1", "tab or line break", 'xyz="0.5\t0 0"'),
    "duplicate_inertial.urdf": ("link2", "2 <inertial> elements", '<inertial><mass value="2"/>'),
    "nan_visual_origin.urdf": ("link1", "'nan' is not a finite number", 'rpy="0 nan 0"'),
    "bad_origin_count.urdf": ("joint2", "has 2 numbers; expected 3", 'xyz="1 0"'),
    "bad_rpy_text.urdf": ("joint1", "'${pi/2}' is not a finite number", "${pi/2}"),
    "bad_axis.urdf": ("joint1", "'z' is not a finite number", '<axis xyz="0 0 z"/>'),
    "zero_axis.urdf": ("joint2", "zero vector", '<axis xyz="0 0 0"/>'),
    "axis_without_xyz.urdf": ("joint2", "<axis> has no xyz", "<axis/>"),
    "nan_limit.urdf": ("joint1", "'nan' is not a finite number", 'lower="nan"'),
    "nan_damping.urdf": ("joint2", "'nan' is not a finite number", 'damping="nan"'),
    "negative_friction.urdf": ("joint2", "friction is negative", 'friction="-0.1"'),
    "safety_controller_without_k_velocity.urdf": ("joint1", "no k_velocity",
                                                  "<safety_controller"),
    # inertia (DEFECTS load by default; strict=True refuses them)
    "negative_mass.urdf": ("link1", "mass -1 kg is negative", "<inertial>"),
    "negative_mass_fixed_link.urdf": ("tool", "mass -0.5 kg is negative", '<link name="tool">'),
    "zero_mass_moving_link.urdf": ("link2", "total mass 0 kg", '<link name="link2">'),
    "moving_link_without_inertial.urdf": ("link2", "total mass 0 kg", '<link name="link2"/>'),
    "zero_mass_with_inertia.urdf": ("tool", "mass is 0 but the inertia tensor is not zero",
                                    '<link name="tool">'),
    "non_pd_inertia.urdf": ("link2", "negative principal moment", "<inertial>"),
    "zero_inertia_with_mass.urdf": ("link1", "not positive definite", "<inertial>"),
    "triangle_inequality.urdf": ("link2", "triangle inequality", "<inertial>"),
}

DEFECTS = {"zero_mass_with_inertia.urdf": "massless_inertia",
           "zero_inertia_with_mass.urdf": "semidefinite",
           "triangle_inequality.urdf": "triangle"}


def _refusal(path: Path | str, **kwargs: bool) -> URDFValidationError:
    """The error load_robot raises for ``path``, within the hang guard."""
    kwargs.setdefault("strict", True)
    start = time.perf_counter()
    with pytest.raises(URDFValidationError) as info:
        load_robot(path, **kwargs)
    assert time.perf_counter() - start < HANG_GUARD_S
    return info.value


def test_corpus_lists_every_file() -> None:
    files = {p.name for p in CORPUS.glob("*.urdf")}
    assert files == set(EXPECTED)
    assert len(files) >= 30


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_corpus_file_is_refused(name: str) -> None:
    element, reason, at_line = EXPECTED[name]
    path = CORPUS / name
    error = _refusal(path)
    assert error.path == str(path.resolve())
    assert str(path.resolve()) in str(error)
    assert reason in error.what
    assert error.element == element
    if element:
        assert repr(element) in error.what
    if at_line is None:
        assert error.line is None
    else:
        lines = path.read_bytes().decode("utf-8", "replace").split("\n")
        assert error.line is not None and at_line in lines[error.line - 1]
        assert f"line {error.line}" in str(error)


@pytest.mark.parametrize("name", sorted(set(EXPECTED) - set(DEFECTS)))
def test_errors_are_refused_without_strict_too(name: str) -> None:
    assert EXPECTED[name][1] in _refusal(CORPUS / name, strict=False).what


@pytest.mark.parametrize("name", sorted(DEFECTS))
def test_defect_loads_listed_once_and_warns(name: str) -> None:
    element, reason, at_line = EXPECTED[name]
    with pytest.warns(URDFDefectWarning) as record:
        robot = load_robot(CORPUS / name)
    assert robot.nv == 2
    (defect,) = robot.defects
    assert defect.kind == DEFECTS[name] and defect.link == element and reason in defect.what
    lines = (CORPUS / name).read_text().split("\n")
    assert defect.line is not None and at_line in lines[defect.line - 1]
    text = str(defect)
    assert "\n" not in text and str((CORPUS / name).resolve()) in text
    assert f"line {defect.line}" in text and defect.effect in text
    assert [str(w.message) for w in record if w.category is URDFDefectWarning] == [text]


def test_allow_bad_inertia_is_a_deprecated_no_op() -> None:
    with pytest.warns(DeprecationWarning, match="retired"):
        with pytest.warns(URDFDefectWarning):
            robot = load_robot(CORPUS / "triangle_inequality.urdf", allow_bad_inertia=True)
    assert len(robot.defects) == 1
    with pytest.warns(DeprecationWarning):
        assert "total mass 0 kg" in _refusal(CORPUS / "zero_mass_moving_link.urdf",
                                             strict=False, allow_bad_inertia=True).what


ARM = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base">{base}</link>
  <link name="link1">
    <inertial><origin xyz="{com} 0 0"/><mass value="1"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.08"/></inertial>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/>
    <axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
</robot>
"""


def arm(base: str = "", com: float = 0.5, ixx: float = 0.01) -> str:
    return ARM.format(base=base, com=com, ixx=ixx)


@pytest.mark.parametrize("base", [
    '<inertial><mass value="-2"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>'
    '</inertial>',
    '<inertial><mass value="0"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>'
    '</inertial>',
    '<inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="5"/>'
    '</inertial>',
    '<inertial><mass value="1"/><inertia ixx="-1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>'
    '</inertial>',
])
def test_anything_on_a_link_that_never_moves_is_a_harmless_defect(base: str) -> None:
    with pytest.warns(URDFDefectWarning):
        robot = load_robot(arm(base))
    (defect,) = robot.defects
    assert defect.link == "base" and defect.joint == "" and "never moves" in defect.effect
    error = _refusal(arm(base))
    assert error.element == "base" and "strict mode refuses defects" in error.what


def test_singular_mass_matrix_at_home_is_an_error() -> None:
    # the link's mass sits on the joint axis and its inertia about that axis is ~0: M = 0
    error = _refusal(arm(com=0.0, ixx=1e-20), strict=False)
    assert "singular at the home posture" in error.what and error.element == "j1"


def test_urdf_text_and_pinocchio_model_are_accepted() -> None:
    import pinocchio as pin

    robot = load_robot(arm())
    assert robot.source == "<urdf string>" and robot.urdf_path is None and robot.nv == 1
    again = load_robot(robot.model)
    assert again.source == "<pinocchio.Model>" and again.nv == 1
    q, v = robot.home(), np.ones(1)
    assert np.allclose(again.terms(q, v).M, robot.terms(q, v).M, rtol=1e-14)
    empty = pin.Model()
    with pytest.raises(ModelLoadError, match="no moving joint"):
        load_robot(empty)


def test_huge_file_is_refused_before_parsing(tmp_path: Path) -> None:
    path = tmp_path / "huge.urdf"
    chunk = b"<!-- " + b"x" * (2**20 - 9) + b" -->\n"
    with path.open("wb") as stream:
        stream.write(b'<?xml version="1.0"?>\n<robot name="huge">\n')
        for _ in range(MAX_FILE_BYTES // len(chunk) + 1):
            stream.write(chunk)
        stream.write(b'<link name="base"/>\n</robot>\n')
    assert "larger than" in _refusal(path).what


def test_too_many_elements_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "crowded.urdf"
    links = "".join(f'<link name="l{i}"/>' for i in range(MAX_ELEMENTS + 1))
    path.write_text(f'<robot name="crowded">{links}</robot>')
    assert f"more than {MAX_ELEMENTS} XML elements" in _refusal(path).what


def test_too_many_attributes_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "wide.urdf"
    attributes = " ".join(f'a{i}="1"' for i in range(MAX_ATTRIBUTES + 1))
    path.write_text(f'<robot name="wide"><link name="base" {attributes}/></robot>')
    error = _refusal(path)
    assert "attributes" in error.what and error.line == 1


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(URDFValidationError, match="not found"):
        validate_urdf(tmp_path / "absent.urdf")
    with pytest.raises(ModelLoadError, match="not found"):
        load_robot(tmp_path / "absent.urdf")


def test_directory_is_refused(tmp_path: Path) -> None:
    with pytest.raises(URDFValidationError, match="not a regular file"):
        validate_urdf(tmp_path)


def test_unreadable_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "locked.urdf"
    path.write_text('<robot name="r"><link name="base"/></robot>')

    def refuse(*args: object, **kwargs: object) -> None:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(os, "open", refuse)  # chmod 0 does not stop root
    with pytest.raises(URDFValidationError, match="not readable .permission denied"):
        validate_urdf(path)


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_registered_robot_passes_and_loads(name: str, recwarn: pytest.WarningsRecorder) -> None:
    assert validate_urdf(resolve_robot(name)[1], strict=True).defects == ()
    robot = load_robot(name, strict=True)
    assert robot.nv > 0 and robot.total_mass > 0
    assert not [w for w in recwarn if "urdf" in str(w.message).lower()]


def test_package_dir_resolves_package_meshes_for_check_and_viewer(tmp_path: Path) -> None:
    import warnings

    from arbitrary_time.check import check_robot
    from arbitrary_time.exceptions import MeshFallbackWarning
    from arbitrary_time.visualization.scene import RobotScene

    share = tmp_path / "elsewhere" / "share"
    (share / "my_arm" / "meshes").mkdir(parents=True)
    mesh = share / "my_arm" / "meshes" / "link.stl"
    mesh.write_text(STL_TRIANGLE)
    folder = tmp_path / "urdf"
    folder.mkdir()
    urdf = folder / "arm.urdf"
    urdf.write_text(arm().replace(
        '<link name="link1">',
        '<link name="link1"><visual><geometry>'
        '<mesh filename="package://my_arm/meshes/link.stl"/></geometry></visual>'))
    without = load_robot(urdf)
    assert check_robot(without, samples=1).missing_meshes
    with pytest.warns(MeshFallbackWarning, match="link.stl"):
        RobotScene(without)
    found = load_robot(urdf, package_dirs=[share])
    (entry,) = check_robot(found, samples=1).meshes
    assert entry.path == mesh.resolve()
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshFallbackWarning)
        scene = RobotScene(found)
    assert [o.meshPath for o in scene.geometry.geometryObjects] == [str(mesh.resolve())]


def test_pinocchio_model_with_its_geometry(tmp_path: Path) -> None:
    import pinocchio as pin

    from arbitrary_time.visualization.scene import RobotScene

    robot = load_robot("twolink")
    geometry = robot.geometry("visual")
    given = load_robot(robot.model, visual_model=geometry)
    scene = RobotScene(given)
    assert len(scene.geometry.geometryObjects) == len(geometry.geometryObjects) > 0
    assert isinstance(given.geometry("visual"), pin.GeometryModel)
    q = given.home()
    assert np.allclose(scene.placements(q), RobotScene(robot).placements(q))


STL_TRIANGLE = """solid t
facet normal 0 0 1
outer loop
vertex 0 0 0
vertex 0.1 0 0
vertex 0 0.1 0
endloop
endfacet
endsolid t
"""
