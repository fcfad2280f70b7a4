"""The identified inertials written into the user's URDF (everything else kept).

Every moving body of the Pinocchio model is a joint's child link plus whatever is rigidly
attached to it (links behind fixed joints, locked joints). Identification sees only the sum,
so the attached links keep their URDF inertials and the child link takes the rest: its
``<inertial>`` is rewritten with the identified mass, centre of mass (``origin xyz``, rpy 0)
and rotational inertia about the centre of mass, in the link's frame (= the joint frame).
Relative mesh file names are made absolute (the file is written elsewhere); comments and the
XML declaration are not kept (the text is re-serialized).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from .. import urdf_text
from ..exceptions import ConfigError
from ..model import RobotModel

_KEYS = (("ixx", 0, 0), ("ixy", 0, 1), ("ixz", 0, 2), ("iyy", 1, 1), ("iyz", 1, 2),
         ("izz", 2, 2))


def child_links(root: ET.Element) -> dict[str, str]:
    """{joint name: child link name} of a URDF tree."""
    out = {}
    for joint in root.findall("joint"):
        child = joint.find("child")
        if child is not None:
            out[joint.get("name", "")] = child.get("link", "")
    return out


def link_inertia(root: ET.Element, link: str) -> pin.Inertia:
    """A link's ``<inertial>`` in its own frame (zero when it has none)."""
    for element in root.findall("link"):
        if element.get("name") != link:
            continue
        inertial = element.find("inertial")
        if inertial is None:
            return pin.Inertia.Zero()
        origin = inertial.find("origin")
        xyz = np.array([float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None
                                           else "0 0 0").split()])
        rpy = [float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None
                                  else "0 0 0").split()]
        mass_el, tensor_el = inertial.find("mass"), inertial.find("inertia")
        mass = float(mass_el.get("value", "0")) if mass_el is not None else 0.0
        tensor = np.zeros((3, 3))
        if tensor_el is not None:
            for key, i, j in _KEYS:
                tensor[i, j] = tensor[j, i] = float(tensor_el.get(key, "0"))
        R = pin.rpy.rpyToMatrix(*rpy)
        return pin.Inertia(mass, xyz, R @ tensor @ R.T)
    raise ConfigError(f"link {link!r} is not in the URDF", "model.urdf")


def child_parameters(model: RobotModel) -> tuple[list[str], np.ndarray, np.ndarray]:
    """(child link of every body, their URDF parameters θ_child, the attached rest θ_rest),
    both (10 n_b,), with body = child + rest in the model.

    Raises:
        ConfigError: the model has no URDF text.
    """
    if model.urdf_text is None:
        raise ConfigError("identification writes the identified inertials into a URDF; this "
                          "model was given as a pinocchio.Model", "identify")
    root = urdf_text.parse(model.urdf_text)
    children = child_links(root)
    links, child, rest = [], [], []
    for j in range(1, model.model.njoints):
        link = children[str(model.model.names[j])]
        own = link_inertia(root, link).toDynamicParameters()
        body = model.model.inertias[j].toDynamicParameters()
        links.append(link)
        child.append(own)
        rest.append(body - own)
    return links, np.concatenate(child), np.concatenate(rest)


def identified_urdf(model: RobotModel, links: list[str], theta_child: np.ndarray) -> str:
    """The user's URDF text with the child links' inertials set to θ_child (10 n_b,)."""
    assert model.urdf_text is not None
    root = urdf_text.parse(model.urdf_text)
    values = {link: pin.Inertia.FromDynamicParameters(theta_child[10 * k:10 * k + 10])
              for k, link in enumerate(links)}
    for element in root.findall("link"):
        inertia = values.get(element.get("name", ""))
        if inertia is None:
            continue
        old = element.find("inertial")
        if old is not None:
            element.remove(old)
        inertial = ET.Element("inertial")
        ET.SubElement(inertial, "origin", xyz=" ".join(repr(float(v)) for v in inertia.lever),
                      rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=repr(float(inertia.mass)))
        tensor = np.asarray(inertia.inertia)
        ET.SubElement(inertial, "inertia",
                      {k: repr(float(tensor[i, j])) for k, i, j in _KEYS})
        element.insert(0, inertial)
    if model.urdf_path is not None:
        _absolute_meshes(root, Path(model.urdf_path).parent)
    return '<?xml version="1.0"?>\n' + urdf_text.serialize(root) + "\n"


def _absolute_meshes(root: ET.Element, folder: Path) -> None:
    """Relative ``<mesh filename>`` made absolute against the URDF's folder."""
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name and "://" not in name and not Path(name).is_absolute():
            mesh.set("filename", str((folder / name).resolve()))
