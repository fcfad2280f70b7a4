"""Mutation harness: corrupted copies of good URDFs are refused or load as physical models.

From each base URDF, ``MUTANTS_PER_BASE`` mutants are made deterministically (one seeded
``random.Random`` per mutant) by one to three edits: on the element tree (delete an element,
drop an attribute, break or negate a number, duplicate a name, re-point or swap a joint's
links, change a joint type, duplicate or move an element) and on the serialized bytes (truncate,
insert garbage, delete a span, flip a bit, prepend an entity DTD). For every mutant
``load_robot`` must either raise an :class:`ArbitraryTimeError` subclass or return a model whose
M(q) at the neutral configuration is finite, symmetric and positive definite. A mutant it loads
without defects must also be physical: moving bodies with positive mass and a positive-definite
inertia about their centre of mass. A mutant it loads with defects must be refused by
``strict=True``, so that strict mode refuses every mutant that is not physical. Run with ``-s``
to see the loaded/refused counts.
"""

from __future__ import annotations

import copy
import random
import time
import warnings
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from arbitrary_time.exceptions import ArbitraryTimeError, URDFDefectWarning, URDFValidationError
from arbitrary_time.model import RobotModel, load_robot
from arbitrary_time.robots import resolve_robot

BASES = ("twolink", "twolink_continuous", "panda", "ur5", "kinova")
MUTANTS_PER_BASE = 300
HANG_GUARD_S = 10.0

BAD_NUMBERS = (
    "abc", "nan", "NaN", "inf", "-inf", "1e999", "-1e999", "", " ", "1 2", "1,5", "0x10",
    "1_0", "${x}", "0", "-0", "-1", "-1e-9", "1e308", "-1e308", "1e12", "1e-320", "+.5e-3",
    "1e", "--1", "1.0.0", "\t1", "1 ", "1e-3", "1e3",
)
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar",
               "spherical", "Revolute", "")
GARBAGE = (b"<", b">", b"&", b'"', b"'", b"\x00", b"\xff", b"\xc3", b"]]>", b"<!--",
           b"&lol;", b"</robot>", b"<link>", b"\n", b"\t", b"<?xml?>")

TreeEdit = Callable[[ET.Element, random.Random], str | None]
ByteEdit = Callable[[bytes, random.Random], tuple[bytes, str]]


# --- edits of the element tree (None: not applicable to this tree) ------------------------
def _numeric(value: str) -> bool:
    try:
        return bool(value.split()) and all(np.isfinite(float(p)) for p in value.split())
    except ValueError:
        return False


def _numbers(root: ET.Element) -> list[tuple[ET.Element, str]]:
    return [(e, k) for e in root.iter() for k, v in e.attrib.items() if _numeric(v)]


def _parents(root: ET.Element) -> dict[ET.Element, ET.Element]:
    return {child: parent for parent in root.iter() for child in parent}


def delete_element(root: ET.Element, rng: random.Random) -> str | None:
    parents = _parents(root)
    element = rng.choice(list(parents))
    parents[element].remove(element)
    return f"delete <{element.tag} {element.attrib.get('name', '')}>"


def drop_attribute(root: ET.Element, rng: random.Random) -> str | None:
    element = rng.choice([e for e in root.iter() if e.attrib])
    key = rng.choice(sorted(element.attrib))
    del element.attrib[key]
    return f"drop <{element.tag}> {key}"


def _edit_number(root: ET.Element, rng: random.Random,
                 change: Callable[[str], str]) -> str | None:
    element, key = rng.choice(_numbers(root))
    pieces = element.attrib[key].split()
    i = rng.randrange(len(pieces))
    pieces[i] = change(pieces[i])
    element.set(key, " ".join(pieces))
    return f"<{element.tag}> {key}={element.attrib[key]!r}"


def bad_number(root: ET.Element, rng: random.Random) -> str | None:
    return _edit_number(root, rng, lambda _: rng.choice(BAD_NUMBERS))


def negate_number(root: ET.Element, rng: random.Random) -> str | None:
    return _edit_number(root, rng, lambda p: repr(-float(p) if float(p) else -1.0))


def duplicate_name(root: ET.Element, rng: random.Random) -> str | None:
    elements = root.findall(rng.choice(("link", "joint")))
    if len(elements) < 2:
        return None
    a, b = rng.sample(elements, 2)
    a.set("name", b.get("name", ""))
    return f"rename <{a.tag}> to {b.get('name')!r}"


def relink(root: ET.Element, rng: random.Random) -> str | None:
    reference = rng.choice(root.findall("joint")).find(rng.choice(("parent", "child")))
    if reference is None:
        return None
    names = [e.get("name", "") for e in root.findall("link")] + ["nowhere", ""]
    reference.set("link", rng.choice(names))
    return f"<{reference.tag} link={reference.get('link')!r}>"


def swap_parent_child(root: ET.Element, rng: random.Random) -> str | None:
    joint = rng.choice(root.findall("joint"))
    parent, child = joint.find("parent"), joint.find("child")
    if parent is None or child is None:
        return None
    parent.attrib, child.attrib = child.attrib, parent.attrib
    return f"swap parent/child of {joint.get('name')!r}"


def change_joint_type(root: ET.Element, rng: random.Random) -> str | None:
    joint = rng.choice(root.findall("joint"))
    joint.set("type", rng.choice(JOINT_TYPES))
    return f"joint {joint.get('name')!r} type={joint.get('type')!r}"


def duplicate_element(root: ET.Element, rng: random.Random) -> str | None:
    parents = _parents(root)
    element = rng.choice(list(parents))
    parent = parents[element]
    parent.insert(list(parent).index(element) + 1, copy.deepcopy(element))
    return f"duplicate <{element.tag} {element.attrib.get('name', '')}>"


def move_element(root: ET.Element, rng: random.Random) -> str | None:
    parents = _parents(root)
    element = rng.choice(list(parents))
    inside = set(element.iter())
    target = rng.choice([e for e in root.iter() if e not in inside])
    parents[element].remove(element)
    target.append(element)
    return f"move <{element.tag}> into <{target.tag}>"


TREE_EDITS: tuple[TreeEdit, ...] = (
    delete_element, drop_attribute, bad_number, bad_number, negate_number, duplicate_name,
    relink, swap_parent_child, change_joint_type, duplicate_element, move_element,
)


# --- edits of the bytes -----------------------------------------------------------------
def truncate(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    at = rng.randrange(len(data))
    return data[:at], f"truncate at byte {at}"


def insert_garbage(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    at = rng.randrange(len(data))
    junk = rng.choice(GARBAGE) if rng.random() < 0.7 else rng.randbytes(rng.randint(1, 8))
    return data[:at] + junk + data[at:], f"insert {junk!r} at byte {at}"


def delete_span(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    at, size = rng.randrange(len(data)), rng.randint(1, 64)
    return data[:at] + data[at + size:], f"delete bytes {at}..{at + size}"


def flip_bit(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    at, bit = rng.randrange(len(data)), rng.randrange(8)
    return data[:at] + bytes([data[at] ^ (1 << bit)]) + data[at + 1:], f"flip bit {bit} @ {at}"


def prepend_entity_dtd(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    head, _, body = data.partition(b"?>")
    return head + b'?><!DOCTYPE robot [<!ENTITY e "x">]>' + body, "prepend entity DTD"


BYTE_EDITS: tuple[ByteEdit, ...] = (truncate, insert_garbage, delete_span, flip_bit,
                                    prepend_entity_dtd)


# --- harness ----------------------------------------------------------------------------
def make_mutant(base: ET.Element, rng: random.Random) -> tuple[bytes, list[str]]:
    """The bytes of one mutant of ``base`` and the edits that made it."""
    root = copy.deepcopy(base)
    count = rng.choice((1, 1, 1, 2, 3))
    edits = [rng.choice(TREE_EDITS + BYTE_EDITS) for _ in range(count)]
    done = [d for d in (e(root, rng) for e in edits if e in TREE_EDITS) if d]
    data = b'<?xml version="1.0"?>\n' + ET.tostring(root, encoding="utf-8", xml_declaration=False)
    for edit in (e for e in edits if e in BYTE_EDITS):
        data, description = edit(data, rng)
        done.append(description)
    return data, done


def assert_physical(robot: RobotModel) -> None:
    """Moving bodies: mass > 0, inertia about the COM PD; M at neutral finite and SPD."""
    for name, body in zip(robot.joint_names, robot.model.inertias[1:]):
        assert np.isfinite(body.mass) and body.mass > 0, f"body of {name}: mass {body.mass}"
        assert np.all(np.isfinite(body.lever)), f"body of {name}: centre of mass"
        assert np.linalg.eigvalsh(body.inertia)[0] > 0, f"body of {name}: inertia not PD"
    assert_simulable(robot)


def assert_simulable(robot: RobotModel) -> None:
    """Total mass > 0; M at neutral finite, symmetric and SPD."""
    assert np.isfinite(robot.total_mass) and robot.total_mass > 0
    M = robot.terms(robot.neutral(), np.zeros(robot.nv)).M
    assert np.all(np.isfinite(M)), "M(q0) not finite"
    assert np.allclose(M, M.T, rtol=1e-12, atol=0.0), "M(q0) not symmetric"
    assert np.linalg.eigvalsh(M)[0] > 0, "M(q0) not positive definite"
    np.linalg.cholesky(M)


def outcome(path: Path) -> str:
    """'loaded' or 'refused: <error class>'; anything else raises."""
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", URDFDefectWarning)
            robot = load_robot(path)
    except ArbitraryTimeError as exc:
        result = f"refused: {type(exc).__name__}"
    else:
        if robot.defects:
            assert_simulable(robot)
            with pytest.raises(URDFValidationError, match="strict mode refuses"):
                load_robot(path, strict=True)
            result = "loaded with defects"
        else:
            assert_physical(robot)
            result = "loaded"
    assert time.perf_counter() - start < HANG_GUARD_S, "load took too long"
    return result


@pytest.mark.parametrize("base_name", BASES)
def test_mutants_are_refused_or_physical(base_name: str, tmp_path: Path) -> None:
    base = ET.parse(resolve_robot(base_name)[1]).getroot()
    counts: Counter[str] = Counter()
    failures: list[str] = []
    start = time.perf_counter()
    for i in range(MUTANTS_PER_BASE):
        data, edits = make_mutant(base, random.Random(f"{base_name}:{i}"))
        path = tmp_path / f"{base_name}_{i:04d}.urdf"
        path.write_bytes(data)
        try:
            counts[outcome(path)] += 1
        except Exception as exc:  # the harness's point: report every non-typed failure
            failures.append(f"{path.name} {edits}: {type(exc).__name__}: {exc}")
    elapsed = time.perf_counter() - start
    print(f"\n{base_name}: {MUTANTS_PER_BASE} mutants in {elapsed:.2f} s, "
          + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    assert not failures, f"{len(failures)} mutants failed:\n" + "\n".join(failures[:20])
    assert counts["loaded"] > 0 and counts["loaded"] < MUTANTS_PER_BASE


def test_enough_mutants() -> None:
    assert MUTANTS_PER_BASE * len(BASES) >= 1000
