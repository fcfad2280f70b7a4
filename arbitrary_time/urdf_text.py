"""Edits of a validated URDF's text before Pinocchio builds it: repaired inertias, joints frozen
at a value, mimic chains resolved to their leader, mesh file names replaced.

The input has passed :func:`arbitrary_time.urdf_validation.validate_urdf` (no DTD, so parsing
it with the standard library expands nothing). Numbers are written with ``repr`` (round trip
exact).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Mapping, Sequence

import numpy as np

from .lazy_import import pin
from .urdf_validation import Mimic

_INERTIA_KEYS = (("ixx", 0, 0), ("ixy", 0, 1), ("ixz", 0, 2), ("iyy", 1, 1), ("iyz", 1, 2),
                 ("izz", 2, 2))


def parse(data: bytes | str) -> ET.Element:
    """The root ``<robot>`` element of validated URDF text."""
    return ET.fromstring(data)


def serialize(root: ET.Element) -> str:
    """URDF text of an element tree."""
    return ET.tostring(root, encoding="unicode")


def set_inertias(root: ET.Element, inertias: Mapping[str, tuple[float, np.ndarray]]) -> None:
    """Replace the mass [kg] and tensor [kg m^2] of the named links' ``<inertial>``."""
    for link in root.findall("link"):
        name = link.get("name", "")
        if name not in inertias:
            continue
        mass, tensor = inertias[name]
        mass_element = _child(_child(link, "inertial"), "mass")
        mass_element.set("value", repr(float(mass)))
        element = _child(_child(link, "inertial"), "inertia")
        for key, i, j in _INERTIA_KEYS:
            element.set(key, repr(float(tensor[i, j])))


def _child(element: ET.Element, tag: str) -> ET.Element:
    """The ``<tag>`` child that validation guarantees."""
    found = element.find(tag)
    if found is None:
        raise KeyError(f"<{element.tag}> has no <{tag}>")
    return found


def freeze_joints(root: ET.Element, values: Mapping[str, float]) -> None:
    """Turn the named moving joints into fixed joints at the given position [rad or m].

    The joint's origin becomes origin * motion(value) about or along its axis, so the child
    link sits where the moving joint at that value would put it.
    """
    for joint in root.findall("joint"):
        name = joint.get("name", "")
        if name not in values:
            continue
        value = float(values[name])
        kind = joint.get("type")
        joint.set("type", "fixed")
        for mimic in joint.findall("mimic"):
            joint.remove(mimic)
        if value == 0.0:
            continue
        axis = joint.find("axis")
        direction = np.array([float(x) for x in axis.get("xyz", "1 0 0").split()]) \
            if axis is not None else np.array([1.0, 0.0, 0.0])
        direction = direction / np.linalg.norm(direction)
        motion = pin.SE3.Identity()
        if kind == "prismatic":
            motion.translation = value * direction
        else:
            motion.rotation = pin.AngleAxis(value, direction).matrix()
        origin = joint.find("origin")
        if origin is None:
            origin = ET.SubElement(joint, "origin")
        xyz = [float(x) for x in origin.get("xyz", "0 0 0").split()]
        rpy = [float(x) for x in origin.get("rpy", "0 0 0").split()]
        placed = pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz)) * motion
        origin.set("xyz", " ".join(repr(float(x)) for x in placed.translation))
        origin.set("rpy", " ".join(repr(float(x))
                                   for x in pin.rpy.matrixToRpy(placed.rotation)))


def resolve_mimic_chains(root: ET.Element, mimics: Sequence[Mimic]) -> None:
    """Point every ``<mimic>`` at its independent leader with the composed multiplier/offset."""
    by_joint = {m.joint: m for m in mimics}
    for joint in root.findall("joint"):
        mimic = joint.find("mimic")
        resolved = by_joint.get(joint.get("name", ""))
        if mimic is None or resolved is None:
            continue
        mimic.set("joint", resolved.leader)
        mimic.set("multiplier", repr(resolved.multiplier))
        mimic.set("offset", repr(resolved.offset))
