"""Pre-parse validation of a URDF, run by ``load_robot`` before Pinocchio reads it.

Pinocchio (through urdfdom) loads negative masses and non-physical inertia tensors without
complaint, and urdfdom replaces an ``<inertial>`` it cannot parse by a massless one, logging a
line on stderr only. :func:`validate_urdf` therefore reads the file itself, with the standard
library's expat parser (for line numbers), and sorts what it finds in two grades.

*Errors* raise :class:`URDFValidationError` naming the file, the link or joint and the line:
the model is unsafe to read or cannot be simulated. In order:

1. file: exists, at most :data:`MAX_FILE_BYTES`, not empty, UTF-8;
2. XML: well formed, no DTD subset (entity expansion, external entities, attribute defaults),
   nesting at most :data:`MAX_DEPTH` deep, at most :data:`MAX_ELEMENTS` elements and
   :data:`MAX_ATTRIBUTES` attributes per element (these bounds keep any file's check short);
3. structure: ``<robot name>`` root, unique material names, named and unique links and joints,
   known joint types (no ``floating``: fixed-base arms only), parent and child links that
   exist, ``<limit>`` where urdfdom requires it, one tree with one root link, ``<mimic>`` on
   a revolute or prismatic joint naming another existing one, neither itself nor a cycle;
4. numbers: every number read is finite, written as urdfdom parses it, with the right count of
   components and a plausible magnitude; joint axes are non-zero;
5. inertia of moving bodies (a *moving body* is the child link of a moving joint plus the
   links fixed to it, which Pinocchio merges into one body): no negative mass, no negative
   principal moment (negative kinetic energy), and a positive total mass.

*Defects* are physically inconsistent but simulable values; the model loads and each defect is
reported once as a :class:`Defect` (file, link, line, what is wrong, what it does to the
simulation): a tensor violating the triangle inequality I1 + I2 >= I3, a zero principal moment
(a point mass or a thin rod), an inertia tensor on a link without mass, and anything at all on
the links that never move (the root and the links welded to it, which the dynamics never see).
``strict=True`` turns every defect into an error. ``load_robot`` adds one error after Pinocchio
has built the model: a joint-space mass matrix that is singular at the home posture.
"""

from __future__ import annotations

import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn
from xml.parsers import expat

import numpy as np

from .exceptions import InputFileError, URDFValidationError
from .files import read_bytes_bounded

MAX_FILE_BYTES = 10 * 1024 * 1024
"""Largest URDF accepted [bytes]: real ones are well below 1 MB, and expat reads a giant token at
only ~10-20 MB/s, so this keeps a hostile file well inside the time budget."""

MAX_DEPTH = 64
"""Deepest element nesting accepted (a URDF needs five levels)."""

MAX_ELEMENTS = 50_000
"""Most XML elements accepted (bounds the validation time; large real arms have a few thousand)."""

MAX_ATTRIBUTES = 64
"""Most attributes accepted on one element (URDF elements have at most seven)."""

MAX_LENGTH = 100.0
"""Largest origin offset accepted [m]; also bounds rpy angles [rad]."""

MAX_MASS = 1e5
"""Largest link mass accepted [kg]."""

MAX_MOVING_JOINTS = 512
"""Most moving joints accepted (a humanoid has about 60)."""

MIN_BODY_MASS = 1e-9
"""Smallest total mass of a moving body accepted [kg] (below it, e.g. a denormal 1e-320 kg,
the mass matrix is numerically singular)."""

MAX_INERTIA = 1e5
"""Largest inertia tensor component accepted [kg m^2]."""

MAX_AXIS = 1e9
"""Largest axis component accepted (Pinocchio normalizes the axis; its square must not overflow)."""

JOINT_TYPES = frozenset({"revolute", "continuous", "prismatic", "fixed", "floating", "planar"})
"""The joint types urdfdom knows."""

_LIMITED_TYPES = frozenset({"revolute", "prismatic"})  # urdfdom refuses these without <limit>
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_PD_RTOL = 1e-12  # smallest principal moment must exceed this fraction of the trace
_TRIANGLE_RTOL = 1e-9  # allowed violation of I1 + I2 >= I3, as a fraction of the trace
_MIN_AXIS_NORM = 1e-9

# The number syntax urdfdom's C++ stream parser reads completely (no nan, inf, hex, commas).
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
# A start tag as written in the file, and its attributes (expat has already checked the syntax).
_START_TAG = re.compile(rb"<[^\s/>]+((?:\s+[^\s=]+\s*=\s*(?:\"[^\"]*\"|'[^']*'))*)\s*/?>")
_RAW_ATTRIBUTE = re.compile(rb"([^\s=]+)\s*=\s*(?:\"([^\"]*)\"|'([^']*)')")
_RAW_BREAK = re.compile(rb"[\t\r\n]")


@dataclass
class _Element:
    """An XML element with its source line.

    Attributes:
        tag: element name.
        attrib: attribute values after XML normalization.
        line: line of the start tag.
        offset: byte offset of the start tag in the file.
        children: child elements in document order.
    """

    tag: str
    attrib: dict[str, str]
    line: int
    offset: int
    children: list[_Element] = field(default_factory=list)

    def all(self, tag: str) -> list[_Element]:
        """The children named ``tag``."""
        return [c for c in self.children if c.tag == tag]


@dataclass
class _Link:
    """What the inertia checks need of a link (``mass`` is None without ``<inertial>``)."""

    name: str
    line: int
    mass: float | None = None
    inertia: np.ndarray | None = None
    inertial_line: int | None = None


@dataclass
class _Joint:
    """What the tree checks need of a joint."""

    name: str
    type: str
    parent: str
    child: str
    line: int
    mimic: tuple[str, float, float, int] | None = None  # leader, multiplier, offset, line


STATIC_EFFECT = "no effect: the link is welded to the root and never moves"


@dataclass(frozen=True)
class Defect:
    """A physically inconsistent but simulable value in a URDF.

    Attributes:
        path: the URDF file (or ``<urdf string>``).
        link: the link the defect is about.
        line: the source line of its ``<inertial>`` (or ``<link>``).
        what: what is wrong.
        effect: what it does to the simulation.
        kind: ``negative_mass``, ``massless_inertia``, ``not_positive``, ``semidefinite`` or
            ``triangle``.
        joint: the moving joint whose body holds the link, "" if the link never moves.
    """

    path: str
    link: str
    line: int | None
    what: str
    effect: str
    kind: str
    joint: str = ""

    def __str__(self) -> str:
        where = f", line {self.line}" if self.line is not None else ""
        return f"{self.path}, link {self.link!r}{where}: {self.what}; {self.effect}"

    def to_dict(self) -> dict[str, object]:
        """A JSON-friendly dict (also carries the one-line text)."""
        return {"link": self.link, "line": self.line, "kind": self.kind, "what": self.what,
                "effect": self.effect, "joint": self.joint, "text": str(self)}


@dataclass(frozen=True)
class Mimic:
    """A joint that follows another: q_joint = multiplier * q_leader + offset.

    Chains (a mimic of a mimic) are resolved to the independent leader.
    """

    joint: str
    leader: str
    multiplier: float
    offset: float
    line: int


@dataclass(frozen=True)
class LinkInertia:
    """A link's inertial values as written (``mass`` None: no ``<inertial>``)."""

    name: str
    mass: float | None
    inertia: np.ndarray | None
    line: int | None
    joint: str  # the moving joint whose body holds the link, "" if it never moves


@dataclass(frozen=True)
class ValidationReport:
    """What :func:`validate_urdf` found in a URDF that it did not refuse.

    Attributes:
        path: the file (or ``<urdf string>``).
        defects: the defects, in file order.
        mimics: the mimic joints, chains resolved to their independent leader.
        links: every link's inertial values, by name.
        joint_types: every joint's type, by name.
        data: the bytes that were checked.
        transmitted: the joints that a ``<transmission>`` drives (``<transmission><joint
            name="..."/>``, ROS's format and the older pr2 one), by name; None when the URDF
            has no ``<transmission>`` at all (then every joint is taken as actuated).
    """

    path: str
    defects: tuple[Defect, ...]
    mimics: tuple[Mimic, ...]
    links: dict[str, LinkInertia]
    joint_types: dict[str, str]
    data: bytes = b""
    transmitted: frozenset[str] | None = None


class _Checker:
    """Raises the errors of one validation run and collects its defects."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.data = b""
        self.defects: list[Defect] = []
        self._breaks: dict[int, frozenset[str]] = {}

    def raw_breaks(self, element: _Element) -> frozenset[str]:
        """The element's attributes written with a raw tab or line break (computed once)."""
        if element.offset not in self._breaks:
            self._breaks[element.offset] = _raw_breaks(self.data, element.offset)
        return self._breaks[element.offset]

    def fail(self, what: str, element: str = "", line: int | None = None) -> NoReturn:
        """Raise URDFValidationError for this file."""
        raise URDFValidationError(what, self.path, element, line)


@dataclass(frozen=True)
class _Owner:
    """The link or joint a message is about."""

    checker: _Checker
    kind: str
    name: str

    def fail(self, what: str, line: int | None) -> NoReturn:
        """Raise URDFValidationError naming this link or joint."""
        self.checker.fail(f"{self.kind} {self.name!r}: {what}", self.name, line)


def validate_urdf(source: Path | str | bytes, *, strict: bool = False,
                  allow_bad_inertia: bool | None = None) -> ValidationReport:
    """Check a URDF before Pinocchio parses it.

    Args:
        source: the URDF file, or its text as ``bytes`` (an in-memory URDF).
        strict: refuse defects too (the first one is raised, with the count of the others).
        allow_bad_inertia: retired; defects load by default now (a DeprecationWarning).

    Returns:
        The defects and mimic joints found.

    Raises:
        URDFValidationError: an error (see the module docstring), or a defect when ``strict``.
    """
    if allow_bad_inertia is not None:
        warnings.warn("allow_bad_inertia is retired: inertia defects load by default and "
                      "strict=True refuses them", DeprecationWarning, stacklevel=2)
    if isinstance(source, bytes):
        checker = _Checker(IN_MEMORY)
        checker.data = _check_bytes(source, checker)
    else:
        checker = _Checker(str(source))
        checker.data = _read_file(Path(source), checker)
    root = _parse_xml(checker.data, checker)
    _check_robot_element(root, checker)
    _check_materials(root, checker)
    links = _read_links(root, checker)
    joints = _read_joints(root, links, checker)
    moving = sum(j.type != "fixed" for j in joints)
    if moving > MAX_MOVING_JOINTS:
        checker.fail(f"the robot has {moving} moving joints; at most {MAX_MOVING_JOINTS} are "
                     f"supported (its dynamics buffers grow with the square of the count)")
    children = _check_tree(links, joints, checker)
    mimics = _check_mimics(joints, checker)
    movers = _movers(links, joints, children)
    _check_inertias(links, joints, children, movers, checker)
    report = ValidationReport(
        checker.path, tuple(checker.defects), mimics,
        {n: LinkInertia(n, k.mass, k.inertia, k.inertial_line or k.line, movers[n])
         for n, k in links.items()},
        {j.name: j.type for j in joints}, checker.data, _transmitted(root))
    if strict:
        refuse_defects(report.defects)
    return report


def refuse_defects(defects: tuple[Defect, ...] | list[Defect]) -> None:
    """Raise for the first defect (``strict`` mode), counting the others.

    Raises:
        URDFValidationError: if there is any defect.
    """
    if not defects:
        return
    first = defects[0]
    more = f" (and {len(defects) - 1} more defect(s))" if len(defects) > 1 else ""
    raise URDFValidationError(f"link {first.link!r}: {first.what}; strict mode refuses "
                              f"defects{more}; --repair-inertia (repair_inertia=True) makes "
                              "such inertias consistent with the smallest change",
                              first.path, first.link, first.line)


IN_MEMORY = "<urdf string>"
"""The name of a URDF given as text in messages."""


# --- file and XML ---------------------------------------------------------------------------
def _read_file(path: Path, checker: _Checker) -> bytes:
    """The file's bytes, refusing missing, huge, empty and non-UTF-8 files."""
    try:
        data = read_bytes_bounded(path, MAX_FILE_BYTES, "URDF file")
    except InputFileError as exc:
        checker.fail(exc.what)
    return _check_bytes(data, checker)


def _check_bytes(data: bytes, checker: _Checker) -> bytes:
    """Refuse oversized, empty and non-UTF-8 text."""
    if len(data) > MAX_FILE_BYTES:
        checker.fail(f"file is larger than {MAX_FILE_BYTES // 2**20} MB; refusing to parse it")
    if not data.strip():
        checker.fail("file is empty")
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        checker.fail(f"file is not UTF-8 text (byte {exc.start})",
                     line=data.count(b"\n", 0, exc.start) + 1)
    return data


def _parse_xml(data: bytes, checker: _Checker) -> _Element:
    """Parse with expat into :class:`_Element` nodes, refusing DTDs and oversized trees."""
    parser = expat.ParserCreate(encoding="UTF-8")
    stack: list[_Element] = []
    top: list[_Element] = []
    count = 0

    def start(tag: str, attrib: dict[str, str]) -> None:
        nonlocal count
        count += 1
        if len(stack) >= MAX_DEPTH:
            checker.fail(f"elements are nested more than {MAX_DEPTH} deep",
                         line=parser.CurrentLineNumber)
        if count > MAX_ELEMENTS:
            checker.fail(f"more than {MAX_ELEMENTS} XML elements; refusing to check them",
                         line=parser.CurrentLineNumber)
        if len(attrib) > MAX_ATTRIBUTES:
            checker.fail(f"<{tag}> has {len(attrib)} attributes; at most {MAX_ATTRIBUTES} "
                         "are accepted", line=parser.CurrentLineNumber)
        element = _Element(tag, attrib, parser.CurrentLineNumber, parser.CurrentByteIndex)
        (stack[-1].children if stack else top).append(element)
        stack.append(element)

    def doctype(name: str, system_id: str | None, public_id: str | None, *_: object) -> None:
        if system_id or public_id:
            checker.fail("DOCTYPE refers to an external DTD; URDF needs no DTD",
                         line=parser.CurrentLineNumber)

    def entity(name: str, *_: object) -> None:
        checker.fail(f"DOCTYPE declares ENTITY {name!r}; entity declarations are refused "
                     "(entity expansion, external entities)", line=parser.CurrentLineNumber)

    def declaration(name: str, *_: object) -> None:  # e.g. ATTLIST defaults urdfdom ignores
        checker.fail(f"DOCTYPE declares {name!r}; DTD declarations are refused, URDF needs none",
                     line=parser.CurrentLineNumber)

    parser.StartElementHandler = start
    parser.EndElementHandler = lambda tag: stack.pop()
    parser.StartDoctypeDeclHandler = doctype
    parser.EntityDeclHandler = entity
    parser.ElementDeclHandler = parser.AttlistDeclHandler = declaration
    parser.NotationDeclHandler = declaration
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        checker.fail(f"malformed XML: {expat.ErrorString(exc.code)}", line=exc.lineno)
    return top[0]


def _raw_breaks(data: bytes, offset: int) -> frozenset[str]:
    """Attributes of the start tag at ``offset`` whose value holds a raw tab or line break.

    Expat normalizes these to spaces, but urdfdom's parser keeps them and then fails to read
    the number, dropping a whole ``<inertial>`` silently; so numbers containing them are refused.
    """
    tag = _START_TAG.match(data, offset)
    if tag is None or not _RAW_BREAK.search(data, tag.start(1), tag.end(1)):
        return frozenset()
    return frozenset(
        m.group(1).decode("utf-8") for m in _RAW_ATTRIBUTE.finditer(tag.group(1))
        if _RAW_BREAK.search(m.group(2) if m.group(2) is not None else m.group(3))
    )


# --- elements and numbers ---------------------------------------------------------------
def _check_robot_element(root: _Element, checker: _Checker) -> None:
    """The root must be a named ``<robot>``."""
    if root.tag != "robot":
        checker.fail(f"root element is <{root.tag}>, expected <robot>", line=root.line)
    if not root.attrib.get("name"):
        checker.fail("<robot> has no name attribute", line=root.line)


def _check_materials(root: _Element, checker: _Checker) -> None:
    """Robot-level ``<material>`` names are unique (urdfdom refuses the model otherwise)."""
    first: dict[str, int] = {}
    for material in root.all("material"):
        name = material.attrib.get("name")
        if name in first:
            checker.fail(f"duplicate material name {name!r} (first at line {first[name]})",
                         line=material.line)
        if name is not None:
            first[name] = material.line


def _name(element: _Element, checker: _Checker) -> str:
    """The element's non-empty name attribute."""
    name = element.attrib.get("name", "")
    if not name:
        checker.fail(f"a <{element.tag}> has no name attribute", line=element.line)
    return name


def _only(parent: _Element, tag: str, owner: _Owner) -> _Element | None:
    """The ``<tag>`` child of ``parent``, None if absent; two of them are an error."""
    found = parent.all(tag)
    if len(found) > 1:
        owner.fail(f"<{parent.tag}> has {len(found)} <{tag}> elements; expected one",
                   found[1].line)
    return found[0] if found else None


def _required(parent: _Element, tag: str, owner: _Owner) -> _Element:
    """The single ``<tag>`` child of ``parent``, which must exist."""
    found = _only(parent, tag, owner)
    if found is None:
        owner.fail(f"<{parent.tag}> has no <{tag}> element", parent.line)
    return found


def _text(element: _Element, attr: str, owner: _Owner) -> str:
    """A required attribute, refusing raw tabs and line breaks (urdfdom cannot read them)."""
    value = element.attrib.get(attr)
    if value is None:
        owner.fail(f"<{element.tag}> has no {attr} attribute", element.line)
    if attr in owner.checker.raw_breaks(element):
        owner.fail(f"<{element.tag}> {attr} contains a tab or line break, which urdfdom cannot "
                   "parse", element.line)
    return value


def _number(piece: str, element: _Element, attr: str, owner: _Owner, bound: float) -> float:
    """One number of an attribute: finite, in urdfdom's syntax, at most ``bound`` in magnitude."""
    value = float(piece) if _NUMBER.fullmatch(piece) else math.nan
    if not math.isfinite(value):
        owner.fail(f"<{element.tag}> {attr}: {_show(piece)} is not a finite number",
                   element.line)
    if abs(value) > bound:
        owner.fail(f"<{element.tag}> {attr}: {piece} is implausibly large (magnitude above "
                   f"{bound:g})", element.line)
    return value


def _scalar(element: _Element, attr: str, owner: _Owner, *, default: float | None = None,
            bound: float = math.inf) -> float:
    """A one-number attribute (``default`` if absent; required if ``default`` is None)."""
    if default is not None and attr not in element.attrib:
        return default
    return _number(_text(element, attr, owner), element, attr, owner, bound)


def _vector(element: _Element, attr: str, owner: _Owner, bound: float, *,
            required: bool = False) -> tuple[float, float, float]:
    """A three-number attribute, space separated as urdfdom splits it (zeros if absent)."""
    if not required and attr not in element.attrib:
        return (0.0, 0.0, 0.0)
    text = _text(element, attr, owner)
    pieces = [p for p in text.split(" ") if p]
    if len(pieces) != 3:
        owner.fail(f"<{element.tag}> {attr}={_show(text)} has {len(pieces)} numbers; "
                   "expected 3", element.line)
    x, y, z = (_number(p, element, attr, owner, bound) for p in pieces)
    return x, y, z


def _check_origin(parent: _Element, owner: _Owner) -> None:
    """The optional ``<origin xyz rpy>`` child holds finite 3-vectors."""
    origin = _only(parent, "origin", owner)
    if origin is not None:
        _vector(origin, "xyz", owner, MAX_LENGTH)
        _vector(origin, "rpy", owner, MAX_LENGTH)


def _show(text: str) -> str:
    """A value for a message, quoted and shortened."""
    return repr(text if len(text) <= 40 else text[:37] + "...")


# --- links and joints -------------------------------------------------------------------
def _read_links(root: _Element, checker: _Checker) -> dict[str, _Link]:
    """Every ``<link>``, by name, with its mass and inertia tensor."""
    links: dict[str, _Link] = {}
    for element in root.all("link"):
        name = _name(element, checker)
        if name in links:
            checker.fail(f"duplicate link name {name!r} (first at line {links[name].line})",
                         name, element.line)
        links[name] = _read_link(element, _Owner(checker, "link", name))
    if not links:
        checker.fail("<robot> has no <link>", line=root.line)
    return links


def _read_link(element: _Element, owner: _Owner) -> _Link:
    """A link's inertial values; visual and collision origins are checked too."""
    for shape in element.all("visual") + element.all("collision"):
        _check_origin(shape, owner)
    link = _Link(owner.name, element.line)
    inertial = _only(element, "inertial", owner)
    if inertial is None:
        return link
    _check_origin(inertial, owner)
    link.mass = _scalar(_required(inertial, "mass", owner), "value", owner, bound=MAX_MASS)
    inertia = _required(inertial, "inertia", owner)
    ixx, ixy, ixz, iyy, iyz, izz = (_scalar(inertia, k, owner, bound=MAX_INERTIA)
                                    for k in _INERTIA_KEYS)
    link.inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    link.inertial_line = inertial.line
    return link


def _read_joints(root: _Element, links: dict[str, _Link], checker: _Checker) -> list[_Joint]:
    """Every ``<joint>``, its numbers checked and its links resolved."""
    joints: dict[str, _Joint] = {}
    for element in root.all("joint"):
        name = _name(element, checker)
        if name in joints:
            checker.fail(f"duplicate joint name {name!r} (first at line {joints[name].line})",
                         name, element.line)
        joints[name] = _read_joint(element, links, _Owner(checker, "joint", name))
    return list(joints.values())


def _read_joint(element: _Element, links: dict[str, _Link], owner: _Owner) -> _Joint:
    """One joint: type, links, origin, axis, limit and dynamics."""
    kind = element.attrib.get("type", "")
    if not kind:
        owner.fail("<joint> has no type attribute", element.line)
    if kind not in JOINT_TYPES:
        owner.fail(f"unknown joint type {_show(kind)}; expected one of "
                   f"{', '.join(sorted(JOINT_TYPES))}", element.line)
    if kind == "floating":
        owner.fail("floating joints are not supported; this toolkit controls fixed-base arms",
                   element.line)
    parent = _link_reference(element, "parent", links, owner)
    child = _link_reference(element, "child", links, owner)
    _check_origin(element, owner)
    if kind != "fixed":
        _check_axis(element, owner)
    _check_limit(element, kind, owner)
    _check_dynamics(element, owner)
    _check_safety_controller(element, owner)
    return _Joint(owner.name, kind, parent, child, element.line, _read_mimic(element, owner))


def _read_mimic(element: _Element, owner: _Owner) -> tuple[str, float, float, int] | None:
    """Optional ``<mimic joint multiplier offset>``: leader name, multiplier, offset, line."""
    mimic = _only(element, "mimic", owner)
    if mimic is None:
        return None
    leader = mimic.attrib.get("joint", "")
    if not leader:
        owner.fail("<mimic> has no joint attribute", mimic.line)
    return (leader, _scalar(mimic, "multiplier", owner, default=1.0, bound=MAX_LENGTH),
            _scalar(mimic, "offset", owner, default=0.0, bound=MAX_LENGTH), mimic.line)


def _link_reference(element: _Element, tag: str, links: dict[str, _Link],
                    owner: _Owner) -> str:
    """The link named by the joint's ``<parent link>`` or ``<child link>``; it must exist."""
    reference = _required(element, tag, owner)
    name = reference.attrib.get("link", "")
    if not name:
        owner.fail(f"<{tag}> has no link attribute", reference.line)
    if name not in links:
        hint = "; add <link name=\"world\"/> to the URDF (the fixed frame the arm is " \
            "mounted on)" if name == "world" and tag == "parent" else ""
        owner.fail(f"{tag} link {name!r} is not defined{hint}", reference.line)
    return name


def _check_axis(element: _Element, owner: _Owner) -> None:
    """A moving joint's optional ``<axis xyz>`` must be finite and non-zero."""
    axis = _only(element, "axis", owner)
    if axis is None:
        return
    if math.hypot(*_vector(axis, "xyz", owner, MAX_AXIS, required=True)) < _MIN_AXIS_NORM:
        owner.fail(f"<axis> xyz={_show(axis.attrib['xyz'])} is a zero vector", axis.line)


def _check_limit(element: _Element, kind: str, owner: _Owner) -> None:
    """``<limit>``: required on revolute/prismatic joints; effort and velocity required."""
    limit = _only(element, "limit", owner)
    if limit is None:
        if kind in _LIMITED_TYPES:
            owner.fail(f"{kind} joint has no <limit> (urdfdom requires effort and velocity)",
                       element.line)
        return
    lower = _scalar(limit, "lower", owner, default=0.0)
    upper = _scalar(limit, "upper", owner, default=0.0)
    for attr in ("effort", "velocity"):
        if _scalar(limit, attr, owner) < 0:
            owner.fail(f"<limit> {attr} is negative", limit.line)
    if kind in _LIMITED_TYPES and lower > upper:
        owner.fail(f"<limit> lower {lower:g} is above upper {upper:g}", limit.line)


def _check_dynamics(element: _Element, owner: _Owner) -> None:
    """Optional ``<dynamics>``: damping and/or friction, finite and non-negative."""
    dynamics = _only(element, "dynamics", owner)
    if dynamics is None:
        return
    if "damping" not in dynamics.attrib and "friction" not in dynamics.attrib:
        owner.fail("<dynamics> has neither damping nor friction", dynamics.line)
    for attr in ("damping", "friction"):
        if _scalar(dynamics, attr, owner, default=0.0) < 0:
            owner.fail(f"<dynamics> {attr} is negative", dynamics.line)


def _check_safety_controller(element: _Element, owner: _Owner) -> None:
    """Optional ``<safety_controller>``: finite numbers, k_velocity required (urdfdom)."""
    safety = _only(element, "safety_controller", owner)
    if safety is None:
        return
    _scalar(safety, "k_velocity", owner)
    for attr in ("soft_lower_limit", "soft_upper_limit", "k_position"):
        _scalar(safety, attr, owner, default=0.0)


# --- kinematic tree ---------------------------------------------------------------------
def _transmitted(root: _Element) -> frozenset[str] | None:
    """The joints named inside the URDF's ``<transmission>`` elements (None: there are none)."""
    transmissions = root.all("transmission")
    if not transmissions:
        return None
    return frozenset(j.attrib.get("name", "") for t in transmissions for j in t.all("joint"))


def _check_tree(links: dict[str, _Link], joints: list[_Joint],
                checker: _Checker) -> dict[str, list[_Joint]]:
    """One root link, one parent joint per link, no cycle; returns the joints by parent."""
    parent_of: dict[str, _Joint] = {}
    children: dict[str, list[_Joint]] = {name: [] for name in links}
    for joint in joints:
        owner = _Owner(checker, "joint", joint.name)
        if joint.parent == joint.child:
            owner.fail(f"connects link {joint.child!r} to itself", joint.line)
        if joint.child in parent_of:
            first = parent_of[joint.child]
            owner.fail(f"link {joint.child!r} is already the child of joint {first.name!r} "
                       f"(line {first.line})", joint.line)
        parent_of[joint.child] = joint
        children[joint.parent].append(joint)
    roots = [name for name in links if name not in parent_of]
    if len(roots) > 1:
        shown = ", ".join(repr(r) for r in roots[:5]) + (", ..." if len(roots) > 5 else "")
        checker.fail(f"{len(roots)} root links ({shown}); the links must form one connected "
                     "tree", roots[1], links[roots[1]].line)
    reached = _subtree(roots[0], children) if roots else set()
    for name in links:
        if name not in reached:
            _fail_cycle(name, parent_of, checker)
    return children


def _subtree(root: str, children: dict[str, list[_Joint]], *, fixed_only: bool = False,
             ) -> set[str]:
    """Links reachable from ``root`` (through fixed joints only, if asked)."""
    seen, todo = {root}, [root]
    while todo:
        for joint in children[todo.pop()]:
            if (joint.type == "fixed" or not fixed_only) and joint.child not in seen:
                seen.add(joint.child)
                todo.append(joint.child)
    return seen


def _fail_cycle(start: str, parent_of: dict[str, _Joint], checker: _Checker) -> NoReturn:
    """Raise for the cycle of joints that ``start`` hangs from (it is not below the root)."""
    path, seen = [start], {start}
    while parent_of[path[-1]].parent not in seen:
        path.append(parent_of[path[-1]].parent)
        seen.add(path[-1])
    loop = path[path.index(parent_of[path[-1]].parent):][::-1]  # each link the next one's parent
    joint = parent_of[loop[0]]
    names = " -> ".join(repr(n) for n in [*loop, loop[0]])
    _Owner(checker, "joint", joint.name).fail(f"the joints form a cycle ({names})", joint.line)


# --- mimic joints -----------------------------------------------------------------------
_MIMIC_TYPES = frozenset({"revolute", "prismatic"})  # one coordinate, q = a q_leader + b


def _check_mimics(joints: list[_Joint], checker: _Checker) -> tuple[Mimic, ...]:
    """Each ``<mimic>`` names another existing moving joint of its size, with no cycle.

    Returns the mimics with chains resolved: if A follows B (A = a B + b) and B follows C
    (B = c C + d), A follows C with multiplier a c and offset a d + b.
    """
    by_name = {j.name: j for j in joints}
    for joint in joints:
        if joint.mimic is None:
            continue
        owner = _Owner(checker, "joint", joint.name)
        leader, _, _, line = joint.mimic
        if leader == joint.name:
            owner.fail("<mimic> names the joint itself", line)
        if leader not in by_name:
            owner.fail(f"<mimic> names joint {leader!r}, which is not defined", line)
        if joint.type not in _MIMIC_TYPES:
            owner.fail(f"a {joint.type} joint cannot mimic another joint (only revolute and "
                       "prismatic joints can)", line)
        if by_name[leader].type not in _MIMIC_TYPES:
            owner.fail(f"<mimic> names {by_name[leader].type} joint {leader!r}; a joint can "
                       "only follow a revolute or prismatic joint", line)
    resolved = []
    for joint in joints:
        if joint.mimic is None:
            continue
        multiplier, offset, seen = 1.0, 0.0, [joint.name]
        current = joint
        while current.mimic is not None:
            leader, a, b, _ = current.mimic
            # q = m q_current + o and q_current = a q_leader + b: q = m a q_leader + (m b + o)
            multiplier, offset = multiplier * a, multiplier * b + offset
            if leader in seen:
                names = " -> ".join(repr(n) for n in [*seen, leader])
                _Owner(checker, "joint", joint.name).fail(
                    f"the <mimic> joints form a cycle ({names})", joint.mimic[3])
            seen.append(leader)
            current = by_name[leader]
        resolved.append(Mimic(joint.name, current.name, multiplier, offset, joint.mimic[3]))
    return tuple(resolved)


# --- inertia ----------------------------------------------------------------------------
def _movers(links: dict[str, _Link], joints: list[_Joint],
            children: dict[str, list[_Joint]]) -> dict[str, str]:
    """For every link, the moving joint whose body holds it ("" for links that never move)."""
    parent_of = {j.child: j for j in joints}
    movers: dict[str, str] = {}
    for name in links:
        link, joint = name, parent_of.get(name)
        while joint is not None and joint.type == "fixed":
            link = joint.parent
            joint = parent_of.get(link)
        movers[name] = joint.name if joint is not None else ""
    return movers


def _check_inertias(links: dict[str, _Link], joints: list[_Joint],
                    children: dict[str, list[_Joint]], movers: dict[str, str],
                    checker: _Checker) -> None:
    """Errors on moving bodies, defects elsewhere; every moving body has positive mass."""
    for link in links.values():
        _check_link_inertia(link, movers[link.name], checker)
    for joint in joints:
        if joint.type == "fixed":
            continue
        body = _subtree(joint.child, children, fixed_only=True)
        mass = sum(links[n].mass or 0.0 for n in body)
        if not mass >= MIN_BODY_MASS:
            fixed = f" (with the {len(body) - 1} link(s) fixed to it)" if len(body) > 1 else ""
            _Owner(checker, "link", joint.child).fail(
                f"is moved by {joint.type} joint {joint.name!r} but has total mass {mass:g} kg"
                f"{fixed}; a moving body needs mass >= {MIN_BODY_MASS:g} kg",
                links[joint.child].line)


def _check_link_inertia(link: _Link, mover: str, checker: _Checker) -> None:
    """Grade one link's mass and tensor: errors on a moving body, defects otherwise."""
    if link.mass is None or link.inertia is None:
        return
    line = link.inertial_line
    body = f"the body moved by joint {mover!r}"

    def defect(kind: str, what: str, effect: str) -> None:
        checker.defects.append(Defect(checker.path, link.name, line, what,
                                      effect if mover else STATIC_EFFECT, kind, mover))

    if link.mass < 0:
        if mover:
            _Owner(checker, "link", link.name).fail(f"mass {link.mass:g} kg is negative", line)
        defect("negative_mass", f"mass {link.mass:g} kg is negative", "")
        return
    if link.mass == 0:
        if np.any(link.inertia):
            trace = float(np.trace(link.inertia))
            lowest = float(np.linalg.eigvalsh(link.inertia)[0])
            if mover and lowest < -_PD_RTOL * float(np.abs(link.inertia).max()):
                _Owner(checker, "link", link.name).fail(
                    f"mass is 0 and the inertia tensor has a negative principal moment "
                    f"({lowest:.6g} kg m^2): it would subtract inertia from {body}", line)
            defect("massless_inertia", "mass is 0 but the inertia tensor is not zero",
                   f"{body} carries this rotational inertia (trace {trace:.4g} kg m^2) "
                   "without any mass")
        return
    moments = np.linalg.eigvalsh(link.inertia)
    scale = _PD_RTOL * max(abs(float(np.sum(moments))), float(np.abs(moments).max()))
    if moments[0] < -scale:
        what = f"inertia tensor has a negative principal moment ({_moments(moments)} kg m^2)"
        if mover:
            _Owner(checker, "link", link.name).fail(
                f"{what}: the kinetic energy of some motions would be negative", line)
        defect("not_positive", what, "")
    elif moments[0] <= scale:
        defect("semidefinite", f"inertia tensor is not positive definite (principal moments "
               f"{_moments(moments)} kg m^2)", f"{body} is simulated as a point mass or thin "
               "rod, without rotational inertia about some axis")
    elif moments[0] + moments[1] < moments[2] - _TRIANGLE_RTOL * float(np.sum(moments)):
        short = (moments[2] - moments[0] - moments[1]) / moments[2]
        defect("triangle", f"principal moments {_moments(moments)} kg m^2 violate the "
               f"triangle inequality I1 + I2 >= I3 by {100 * short:.2g} %",
               f"no rigid body has these moments; {body} is simulated with them as written")


def _moments(moments: np.ndarray) -> str:
    """Principal moments for a message."""
    return ", ".join(f"{m:.6g}" for m in moments)
