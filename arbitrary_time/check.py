r"""The dynamics doctor behind ``atc-sim check``: is a loaded arm's M, C, G consistent?

:func:`check_robot` describes a :class:`~arbitrary_time.model.RobotModel` (joints, sizes,
locked joints, mass, the visual meshes its URDF names and whether they resolve) and measures
six identities of Eq. (1), and the forward kinematics against yourdfpy, on ``samples`` random
states: q from :meth:`~arbitrary_time.model.RobotModel.random_configuration`, v and a standard
normal.

=====================  ==========================================================  =========
identity               measured value (max over the samples; min for "M > 0")       limit
=====================  ==========================================================  =========
M symmetric            max|M - M^T| / max|M|                                        <= 1e-9
M positive definite    lambda_min(M) / lambda_max(M)                                > 1e-12
Mdot = C + C^T         max|Mdot_fd - (C + C^T)| / s,  s = max(max|Mdot_fd|,          <= 1e-5
                       max|C + C^T|, max|M| max|v|)
C v + G = rnea(q,v,0)  max|C v + G - rnea| / max(max|C v + G|, max|rnea|,          <= 1e-9
                       max|M| max|v|^2)
aba(rnea(a)) = a       max|aba(q, v, rnea(q, v, a)) - a| / max|a|                   <= 1e-9
M = rnea(q,0,e_i) - G  max|M_crba - M_rnea| / max|M|                                <= 1e-9
FK = yourdfpy FK       max over link frames of the position [m] and rotation-matrix  <= 1e-9
                       error between Pinocchio and yourdfpy's own URDF kinematics
=====================  ==========================================================  =========

Why these limits:

* Algebraic identities (1e-9). Each side is a recursive algorithm over the kinematic tree whose
  round-off is a few machine epsilons (2.2e-16) per body, about 1e-15 relative for a 7-joint
  arm (measured: at most 3e-14 on every registered robot). A wrong model, frame or sign gives an
  O(1) relative error. 1e-9 leaves five orders of magnitude on either side. The round trip
  through ABA loses another factor of cond(M) (measured at most 2.4e4, residual 2e-13), so an
  arm passes it up to cond(M) of about 1e6; a worse-conditioned model fails it, rightly, since
  the simulator's forward dynamics loses those digits too.
* Positive definiteness (1e-12). ``eigvalsh`` returns eigenvalues to within a few machine
  epsilons of lambda_max, so only lambda_min > 1e-12 lambda_max is distinguishable from a
  singular M (registered arms: at least 4e-5).
* Finite differences (1e-5). Mdot is the central difference of M along
  ``integrate(q, v, +-eps)`` with eps = 1e-6 s: truncation error O(eps^2) ~ 1e-12 relative,
  round-off ~ 2.2e-16 / eps ~ 2e-10 relative to max|M| (measured: at most 1e-8). The scale
  floor max|M| max|v| keeps an arm whose M does not depend on q (Mdot = 0, e.g. one joint)
  from failing on round-off alone. A wrong C is off by O(1).
* The torque floor max|M| max|v|^2 plays the same role for C v + G when both sides vanish.
* Kinematics (1e-9). yourdfpy parses the URDF independently of urdfdom and computes each
  joint's transform (origin times motion, mimic rules) itself; the check composes them from
  the root outwards, one matrix product per joint, for every link frame and every sample
  (yourdfpy's scene-graph lookup would cost seconds per frame on a chain of hundreds of
  joints). Both sides are a product of a few rotations per joint, so they agree to ~1e-15
  (measured on every registered arm). A joint axis, origin or locked joint handled wrongly on
  the way to Pinocchio moves a link by O(its length). Locked joints sit at zero on both sides.

Missing meshes never fail the check (the dynamics do not use them); they are listed, as are
the URDF's defects and any inertia repairs. A Pinocchio model given without a URDF is measured
without the kinematics cross-check (the report lists one identity fewer).
"""

from __future__ import annotations

import functools
import io
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pinocchio as pin
import yourdfpy

from .exceptions import CheckFailed, ParameterError
from .inertia_repair import Repair, format_repairs
from .meshes import MeshFile, package_dir_hint, resolve_mesh
from .model import Array, RobotModel, undriven_message
from .naming import printable
from .urdf_validation import Defect, Mimic

FD_STEP = 1e-6
"""Time step of the central difference for Mdot [s]."""

ALGEBRAIC_TOL = 1e-9
"""Relative limit of the algebraic identities."""

FD_TOL = 1e-5
"""Relative limit of the finite-difference identity Mdot = C + C^T."""

PD_TOL = 1e-12
"""Lower bound on lambda_min(M) / lambda_max(M)."""

_TINY = np.finfo(float).tiny


@dataclass(frozen=True)
class IdentityCheck:
    """One measured identity.

    Attributes:
        key: short identifier (``symmetry``, ``positive_definite``, ``passivity``, ``bias``,
            ``round_trip``, ``columns``).
        name: the identity, as printed.
        measure: what ``value`` is.
        value: the residual (largest over the samples) or, for ``at_least`` checks, the
            smallest value seen; dimensionless.
        limit: the tolerance.
        at_least: True if the check passes when ``value > limit``, else when ``value <= limit``.
    """

    key: str
    name: str
    measure: str
    value: float
    limit: float
    at_least: bool = False

    @property
    def passed(self) -> bool:
        """Whether the identity holds; a NaN value fails."""
        if self.at_least:
            return bool(self.value > self.limit)
        return bool(self.value <= self.limit)

    @property
    def criterion(self) -> str:
        """The pass condition, e.g. ``<= 1e-09``."""
        return f"{'>' if self.at_least else '<='} {self.limit:.0e}"

    @property
    def verdict(self) -> str:
        """``PASS`` or ``FAIL``."""
        return "PASS" if self.passed else "FAIL"


@dataclass(frozen=True)
class CheckReport:
    """Everything ``atc-sim check`` prints about one robot.

    Attributes:
        name: registered name, or the URDF's robot name.
        source: what was loaded (registered name or URDF path).
        urdf_path: the URDF file (None: text or a Pinocchio model).
        joints: (name, type) of every moving joint, in model order.
        nq: configuration size.
        nv: number of degrees of freedom.
        locked_joints: joints frozen at load time.
        total_mass: mass of the moving bodies [kg].
        meshes: visual mesh files, each listed once, in order of appearance.
        identities: the measured identities.
        samples: number of random states measured.
        seed: seed of the random generator.
        defects: the URDF's defects (one line each).
        repairs: the inertias repaired at load time.
        mimic_joints: the joints that follow another.
        actuation: how the actuated joints are known (``RobotModel.actuation``).
        undriven_joints: the moving joints without a ``<transmission>`` (when others have one).
    """

    name: str
    source: str
    urdf_path: Path | None
    joints: tuple[tuple[str, str], ...]
    nq: int
    nv: int
    locked_joints: tuple[str, ...]
    total_mass: float
    meshes: tuple[MeshFile, ...]
    identities: tuple[IdentityCheck, ...]
    samples: int
    seed: int
    defects: tuple[Defect, ...] = ()
    repairs: tuple[Repair, ...] = ()
    mimic_joints: tuple[Mimic, ...] = ()
    actuation: str = "assumed"
    undriven_joints: tuple[str, ...] = ()

    @property
    def passed(self) -> bool:
        """True if every identity holds."""
        return all(c.passed for c in self.identities)

    @property
    def failures(self) -> tuple[IdentityCheck, ...]:
        """The identities that do not hold."""
        return tuple(c for c in self.identities if not c.passed)

    @property
    def missing_meshes(self) -> tuple[MeshFile, ...]:
        """Mesh files that could not be found."""
        return tuple(m for m in self.meshes if m.missing)

    @property
    def reason(self) -> str:
        """One line naming the failed identities, or "" if all hold."""
        return "; ".join(f"{c.name}: {c.value:.3g} not {c.criterion}" for c in self.failures)

    def identity(self, key: str) -> IdentityCheck:
        """The identity with this key.

        Raises:
            KeyError: no such key.
        """
        for c in self.identities:
            if c.key == key:
                return c
        raise KeyError(key)


def check_robot(model: RobotModel, *, samples: int = 5, seed: int = 0) -> CheckReport:
    """Describe a robot and measure its dynamics identities on random states.

    Args:
        model: the loaded robot.
        samples: number of random states (q, v, a), at least 1.
        seed: seed of ``numpy.random.default_rng``.

    Raises:
        ParameterError: samples < 1.
    """
    if not isinstance(samples, int) or samples < 1:
        raise ParameterError("samples", samples, "an integer >= 1", "check_robot")
    return CheckReport(
        name=model.name, source=model.source, urdf_path=model.urdf_path,
        joints=tuple(zip(model.joint_names, model.joint_types)), nq=model.nq, nv=model.nv,
        locked_joints=model.locked_joints, total_mass=model.total_mass,
        meshes=visual_meshes(model),
        identities=measure_identities(model, np.random.default_rng(seed), samples),
        samples=samples, seed=seed, defects=model.defects, repairs=model.repairs,
        mimic_joints=model.mimic_joints, actuation=model.actuation,
        undriven_joints=model.undriven_joints,
    )


def require_pass(report: CheckReport) -> None:
    """Raise if any identity failed.

    Raises:
        CheckFailed: with the failed identities on one line, located at the URDF.
    """
    if not report.passed:
        raise CheckFailed(f"dynamics identities fail: {report.reason}",
                          str(report.urdf_path or report.source))


ACTUATION_TEXT = {
    "transmission": "every joint (each has a <transmission>)",
    "assumed": "every joint, assumed (the URDF has no <transmission>; the method needs all "
               "joints driven)",
    "model": "every joint, assumed (a Pinocchio model carries no actuation)",
}


def format_report(report: CheckReport) -> str:
    """The report as text: robot, joints, mass, meshes, one line per identity, verdict."""
    lines = [
        f"robot    {printable(report.name)} (source: {printable(report.source)})",
        f"URDF     {printable(report.urdf_path or report.source)}",
        f"sizes    nq = {report.nq}, nv = {report.nv}",
        *_joint_lines(report),
        *(f"mimic    {printable(m.joint)} = {m.multiplier:g} * {printable(m.leader)} + "
          f"{m.offset:g}" for m in report.mimic_joints),
        f"locked   {printable(', '.join(report.locked_joints)) or 'none'}",
        f"actuated {ACTUATION_TEXT.get(report.actuation, report.actuation)}"
        if not report.undriven_joints else
        f"actuated warning: {printable(undriven_message(report.undriven_joints))}",
        f"mass     {report.total_mass:.6g} kg",
        *_defect_lines(report),
        *_mesh_lines(report),
        f"identities on {report.samples} random states (seed {report.seed}):",
        f"  {'identity':<24} {'measure':<28} {'value':>9}  {'limit':<9} result",
        *(f"  {c.name:<24} {c.measure:<28} {c.value:>9.2e}  {c.criterion:<9} {c.verdict}"
          for c in report.identities),
        "check: PASS" if report.passed else f"check: FAIL ({report.reason})",
    ]
    return "\n".join(lines)


def _joint_lines(report: CheckReport) -> list[str]:
    names = [printable(name) for name, _ in report.joints]  # URDF text: no control characters
    width = max(len(name) for name in names)
    return [f"{'joints' if i == 0 else '':<8} {i + 1:>2} {name:<{width}}  {kind}"
            for i, (name, (_, kind)) in enumerate(zip(names, report.joints))]


def _defect_lines(report: CheckReport) -> list[str]:
    repaired = {r.link for r in report.repairs}
    lines = [f"defects  {len(report.defects)}" + (f" ({len(repaired)} repaired)"
                                                  if repaired else "")]
    lines += [f"         {'[repaired] ' if d.link in repaired else ''}{printable(d)}"
              for d in report.defects]
    if any(d.link not in repaired for d in report.defects):
        lines.append("         fix: --repair-inertia makes them consistent (smallest change), "
                     "--strict refuses them")
    if report.repairs:
        lines += ["repairs", format_repairs(report.repairs)]
    return lines


def _mesh_lines(report: CheckReport) -> list[str]:
    missing = report.missing_meshes
    lines = [f"meshes   {len(report.meshes)} visual mesh files: "
             f"{len(report.meshes) - len(missing)} resolved, {len(missing)} missing"]
    folder = report.urdf_path.parent if report.urdf_path is not None else None
    hints: dict[str, list[str]] = {}
    for mesh in missing:
        hints.setdefault(package_dir_hint(mesh.filename, folder), []).append(mesh.filename)
    for hint, names in hints.items():
        more = f" and {len(names) - 1} more" if len(names) > 1 else ""
        lines.append(f"         missing {printable(names[0])}{more}: {printable(hint)}")
    return lines


# --- meshes ---------------------------------------------------------------------------------
def visual_meshes(model: RobotModel) -> tuple[MeshFile, ...]:
    """The mesh files of the robot's ``<visual>`` geometry, each once, resolved.

    The URDF text has been validated by ``load_robot`` (no DTD, so no entity expansion). A
    Pinocchio model source lists the mesh paths of its visual GeometryModel.
    """
    if model.urdf_text is None:
        paths = [o.meshPath for o in model.geometry("visual").geometryObjects if o.meshPath]
        return tuple(resolve_mesh(p, None, ()) for p in dict.fromkeys(paths))
    root = ET.fromstring(model.urdf_text)
    names = [m.get("filename", "") for m in root.iterfind("link/visual/geometry/mesh")]
    folder = model.urdf_path.parent if model.urdf_path is not None else None
    return tuple(resolve_mesh(n, folder, model.package_dirs) for n in dict.fromkeys(names))


# --- identities -----------------------------------------------------------------------------
@dataclass(frozen=True)
class _Identity:
    key: str
    name: str
    measure: str
    limit: float
    residual: Callable[[RobotModel, Array, Array, Array], float]
    at_least: bool = False


def _symmetry(model: RobotModel, q: Array, v: Array, a: Array) -> float:
    M = model.compute_mcg(q, v)[0]
    return _ratio(np.abs(M - M.T).max(), np.abs(M).max())


def _positive_definite(model: RobotModel, q: Array, v: Array, a: Array) -> float:
    M = model.compute_mcg(q, v)[0]
    if not np.all(np.isfinite(M)):
        return float("nan")
    w = np.linalg.eigvalsh(M)
    return _ratio(w[0], np.abs(w).max())


def _passivity(model: RobotModel, q: Array, v: Array, a: Array) -> float:
    M, C, _ = model.compute_mcg(q, v)
    M_plus = model.compute_mcg(model.integrate(q, v, FD_STEP), v)[0]
    M_minus = model.compute_mcg(model.integrate(q, v, -FD_STEP), v)[0]
    M_dot = (M_plus - M_minus) / (2.0 * FD_STEP)
    S = C + C.T
    return _ratio(np.abs(M_dot - S).max(), np.abs(M_dot).max(), np.abs(S).max(),
                  np.abs(M).max() * np.abs(v).max())


def _bias(model: RobotModel, q: Array, v: Array, a: Array) -> float:
    M, C, G = model.compute_mcg(q, v)
    lhs = C @ v + G
    rhs = model.inverse_dynamics(q, v, np.zeros(model.nv))
    return _ratio(np.abs(lhs - rhs).max(), np.abs(lhs).max(), np.abs(rhs).max(),
                  np.abs(M).max() * np.abs(v).max() ** 2)


def _round_trip(model: RobotModel, q: Array, v: Array, a: Array) -> float:
    back = model.forward_dynamics(q, v, model.inverse_dynamics(q, v, a))
    return _ratio(np.abs(back - a).max(), np.abs(a).max())


def _columns(model: RobotModel, q: Array, v: Array, a: Array) -> float:
    M, _, G = model.compute_mcg(q, v)
    zero = np.zeros(model.nv)
    M_rnea = np.column_stack([model.inverse_dynamics(q, zero, e) - G for e in np.eye(model.nv)])
    return _ratio(np.abs(M - M_rnea).max(), np.abs(M).max())


@functools.lru_cache(maxsize=8)
def _independent_urdf(text: str) -> yourdfpy.URDF:
    """The URDF as given, parsed by yourdfpy (kinematics only, no meshes, no scene graph)."""
    return yourdfpy.URDF.load(io.BytesIO(text.encode("utf-8")), build_scene_graph=False,
                              load_meshes=False,
                              build_collision_scene_graph=False, load_collision_meshes=False)


def _yourdfpy_link_poses(urdf: yourdfpy.URDF) -> dict[str, Array]:
    """Pose of every link in the root's frame from yourdfpy's own joint transforms.

    Each joint's transform (origin and motion, mimic rules applied, at the configuration last
    given to ``update_cfg``) is yourdfpy's; they are composed from the root link outwards,
    one product per joint, so the cost is linear in the number of joints (yourdfpy's
    scene-graph lookup costs seconds per frame on chains of hundreds of joints).
    """
    children: dict[str, list] = {}
    for joint in urdf.robot.joints:
        children.setdefault(joint.parent, []).append(joint)
    roots = sorted({link.name for link in urdf.robot.links} -
                   {joint.child for joint in urdf.robot.joints})
    poses = {root: np.eye(4) for root in roots}
    stack = list(roots)
    while stack:
        link = stack.pop()
        for joint in children.get(link, ()):
            poses[joint.child] = poses[link] @ urdf._forward_kinematics_joint(joint)[0]
            stack.append(joint.child)
    return poses


def _kinematics(model: RobotModel, q: Array, v: Array, a: Array) -> float:
    urdf = _independent_urdf(model.kinematics_text)
    cfg = dict.fromkeys(urdf.actuated_joint_names, 0.0)  # locked joints at zero (cached object)
    for name, kind in zip(model.joint_names, model.joint_types):  # yourdfpy moves the mimics
        i = model.model.joints[model.model.getJointId(name)].idx_q
        cfg[name] = float(np.arctan2(q[i + 1], q[i])) if kind == "continuous" else float(q[i])
    urdf.update_cfg(cfg)
    poses = _yourdfpy_link_poses(urdf)
    data = model.data  # a second Data costs seconds on long chains
    pin.framesForwardKinematics(model.model, data, q)
    worst = 0.0
    for frame_id, frame in enumerate(model.model.frames):
        if frame.type != pin.FrameType.BODY or frame.name not in poses:
            continue
        T = poses[frame.name]
        placement = data.oMf[frame_id]
        worst = max(worst, float(np.abs(T[:3, 3] - placement.translation).max()),
                    float(np.abs(T[:3, :3] - placement.rotation).max()))
    return worst


IDENTITIES: tuple[_Identity, ...] = (
    _Identity("symmetry", "M symmetric", "max|M-M^T|/max|M|", ALGEBRAIC_TOL, _symmetry),
    _Identity("positive_definite", "M positive definite", "min eig(M)/max eig(M)", PD_TOL,
              _positive_definite, at_least=True),
    _Identity("passivity", "Mdot = C + C^T", "rel. error (central diff.)", FD_TOL, _passivity),
    _Identity("bias", "C v + G = rnea(q,v,0)", "rel. error", ALGEBRAIC_TOL, _bias),
    _Identity("round_trip", "aba(rnea(a)) = a", "max|error|/max|a|", ALGEBRAIC_TOL,
              _round_trip),
    _Identity("columns", "M = rnea(q,0,e_i) - G", "max|error|/max|M|", ALGEBRAIC_TOL,
              _columns),
    _Identity("kinematics", "FK = yourdfpy FK", "max|pose error| (m, rot.)", ALGEBRAIC_TOL,
              _kinematics),
)
"""The identities measured by :func:`check_robot`, in report order."""


def measure_identities(model: RobotModel, rng: np.random.Generator,
                       samples: int) -> tuple[IdentityCheck, ...]:
    """Worst value of every identity over ``samples`` random states (NaN propagates).

    The kinematics cross-check needs a URDF: a Pinocchio model source is measured without it.
    """
    states = [_random_state(model, rng) for _ in range(samples)]
    checks = []
    for ident in IDENTITIES:
        if ident.key == "kinematics" and model.urdf_text is None:
            continue
        values = np.array([ident.residual(model, *state) for state in states])
        worst = values.min() if ident.at_least else values.max()
        checks.append(IdentityCheck(ident.key, ident.name, ident.measure, float(worst),
                                    ident.limit, ident.at_least))
    return tuple(checks)


def _random_state(model: RobotModel, rng: np.random.Generator) -> tuple[Array, Array, Array]:
    q = model.random_configuration(rng)
    return q, rng.standard_normal(model.nv), rng.standard_normal(model.nv)


def _ratio(value: float, *scales: float) -> float:
    """value / the largest scale, with a floor that keeps 0 / 0 at 0."""
    return float(value / max(*scales, _TINY))
