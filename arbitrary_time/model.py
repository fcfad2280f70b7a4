"""RobotModel: a URDF arm as a Pinocchio model, with M, C, G and configuration-space arithmetic."""

from __future__ import annotations

import copy
import functools
import hashlib
import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, Sequence

import numpy as np
from numpy.typing import NDArray

from . import urdf_text
from .exceptions import ModelLoadError, URDFDefectWarning, URDFValidationError
from .files import path_problem
from .inertia_repair import Repair, repair_defects
from .robots import GRAVITY, ROBOTS, RobotEntry, resolve_robot
from .stderr_capture import native_stderr
from .urdf_validation import (
    IN_MEMORY,
    Defect,
    Mimic,
    ValidationReport,
    refuse_defects,
    validate_urdf,
)

if TYPE_CHECKING:
    import pinocchio as pin
else:
    from .lazy_import import pin

Array = NDArray[np.float64]

_JOINT_KINDS = {
    "JointModelRX": "revolute", "JointModelRY": "revolute", "JointModelRZ": "revolute",
    "JointModelRevoluteUnaligned": "revolute",
    "JointModelRUBX": "continuous", "JointModelRUBY": "continuous", "JointModelRUBZ": "continuous",
    "JointModelRevoluteUnboundedUnaligned": "continuous",
    "JointModelPX": "prismatic", "JointModelPY": "prismatic", "JointModelPZ": "prismatic",
    "JointModelPrismaticUnaligned": "prismatic",
    "JointModelPlanar": "planar", "JointModelTranslation": "translation",
}


class DynamicsTerms(NamedTuple):
    r"""The terms of Eq. (1), :math:`M(q)\ddot q + C(q,\dot q)\dot q + G(q) = \tau + \tau_{ext}`.

    Attributes:
        q: configuration, shape (nq,) [rad or m].
        dq: joint velocity, shape (nv,) [rad/s or m/s].
        M: joint-space inertia matrix, symmetric, shape (nv, nv) [kg m^2].
        C: Coriolis matrix with :math:`\dot M = C + C^T`, shape (nv, nv) [kg m^2/s].
        G: generalized gravity, shape (nv,) [N m].
    """

    q: Array
    dq: Array
    M: Array
    C: Array
    G: Array

    @property
    def p(self) -> Array:
        r"""Generalized momentum :math:`p = M \dot q`, shape (nv,) [kg m^2/s]."""
        return self.M @ self.dq


class RobotModel:
    """A fixed-base arm loaded from URDF, with the dynamics the observers and controllers need.

    Build one with :func:`load_robot`. The Pinocchio ``model`` is treated as immutable; each
    RobotModel owns one ``data`` workspace, so use one RobotModel per thread.

    Attributes:
        model: the Pinocchio model that is simulated (locked joints removed, mimic joints kept
            as Pinocchio mimic joints without their own coordinate).
        source: what was loaded: a registered name, a URDF path, ``<urdf string>`` or
            ``<pinocchio.Model>``.
        urdf_path: the URDF file, or None (text or Pinocchio model).
        urdf_text: the URDF text as given (None for a Pinocchio model).
        defects: what is questionable in the URDF (:class:`~arbitrary_time.urdf_validation.Defect`).
        repairs: the inertias changed by ``repair_inertia``
            (:class:`~arbitrary_time.inertia_repair.Repair`).
        mimic_joints: the joints that follow another (leader, multiplier, offset).
        load_options: the options of :func:`load_robot` that shaped the model (recorded with
            every run, so a replay rebuilds the same model).
        aba: forward dynamics ``aba(model, data, q, v, tau)``: Pinocchio's ABA, or, for models
            with mimic joints (which Pinocchio's ABA does not support), CRBA and a solve.
        coriolis: ``coriolis(model, data, q, v)``, the Coriolis matrix: Pinocchio's, or for
            mimic joints :class:`MimicCoriolis` (Pinocchio 4.1's is wrong for them).
        actuation: how the joints are known to be driven: ``"transmission"`` (the URDF's
            ``<transmission>`` elements name every moving joint), ``"partial"`` (they leave
            out ``undriven_joints``, simulated as driven with a warning; ``strict`` refuses
            them), ``"assumed"`` (the URDF has none), ``"model"`` (a Pinocchio model).
        undriven_joints: the moving joints without a ``<transmission>`` (``"partial"``).
    """

    actuation = "assumed"
    undriven_joints: tuple[str, ...] = ()

    def __init__(self, model: pin.Model, *, source: str, urdf_path: Path | None,
                 urdf_text: str | None, package_dirs: Sequence[Path], locked: Sequence[str],
                 entry: RobotEntry | None, geometry_base: pin.Model | None,
                 geometry_text: str | None, reduce_geometry: Sequence[str],
                 reference_q: Array | None, checksum: str,
                 defects: Sequence[Defect] = (), repairs: Sequence[Repair] = (),
                 mimics: Sequence[Mimic] = (), load_options: dict[str, Any] | None = None,
                 geometry_models: dict[str, pin.GeometryModel] | None = None,
                 expanded: pin.Model | None = None, chains: Sequence[Mimic] = ()) -> None:
        self.model = model
        try:
            self.data = model.createData()
        except MemoryError:
            raise ModelLoadError(f"not enough memory for the dynamics buffers of {model.nv} "
                                 f"joints", source) from None
        self.source = source
        self.urdf_path = urdf_path
        self.urdf_text = urdf_text
        self.package_dirs = [Path(p) for p in package_dirs]
        self.locked_joints = tuple(locked)
        self.entry = entry
        self.defects = tuple(defects)
        self.repairs = tuple(repairs)
        self.mimic_joints = tuple(mimics)
        self.load_options = dict(load_options or {})
        self.checksum = checksum
        self._geometry_base = geometry_base
        self._geometry_text = geometry_text
        self._reduce_geometry = tuple(reduce_geometry)
        self._reference_q = reference_q
        self._geometry_models = dict(geometry_models or {})
        self._chains = tuple(chains)
        self._joints = [j for j in model.joints[1:] if j.nv > 0]  # mimic joints have none
        self.joint_names: tuple[str, ...] = tuple(
            model.names[j.id] for j in self._joints)
        self.joint_types: tuple[str, ...] = tuple(
            _JOINT_KINDS.get(j.shortname(), j.shortname()) for j in self._joints)
        self.is_vector_space = model.nq == model.nv
        has_mimic = any(j.shortname() == "JointModelMimic" for j in model.joints[1:])
        self.aba = crba_forward_dynamics if has_mimic else pin.aba
        self.coriolis = pin.computeCoriolisMatrix if expanded is None else \
            MimicCoriolis(model, expanded)

    # --- sizes and limits -------------------------------------------------------------
    @property
    def nq(self) -> int:
        """Dimension of the configuration vector."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Number of joint velocities (degrees of freedom)."""
        return int(self.model.nv)

    @property
    def name(self) -> str:
        """Registered name, or the URDF's robot name."""
        return self.entry.name if self.entry else str(self.model.name)

    @property
    def total_mass(self) -> float:
        """Mass of all moving bodies [kg]."""
        return float(sum(i.mass for i in self.model.inertias[1:]))

    @property
    def effort_limit(self) -> Array:
        """Actuator torque limits from the URDF, shape (nv,) [N m]; 0 means none given."""
        return np.array(self.model.effortLimit, dtype=float)

    @property
    def lower_limit(self) -> Array:
        """Lower position limits, shape (nq,)."""
        return np.array(self.model.lowerPositionLimit, dtype=float)

    @property
    def upper_limit(self) -> Array:
        """Upper position limits, shape (nq,)."""
        return np.array(self.model.upperPositionLimit, dtype=float)

    @property
    def gravity(self) -> float:
        """Magnitude of gravity along -z [m/s^2]."""
        return float(-self.model.gravity.linear[2])

    # --- configuration space ----------------------------------------------------------
    def neutral(self) -> Array:
        """Neutral configuration (all joint angles zero), shape (nq,)."""
        return np.array(pin.neutral(self.model))

    def home(self) -> Array:
        """A posture inside the joint ranges, shape (nq,).

        The registered home if one is given, else the middle of every finite range, else
        neutral (continuous joints).
        """
        if self.entry is not None and self.entry.home and len(self.entry.home) == self.nv \
                and self.is_vector_space:
            return np.array(self.entry.home, dtype=float)
        q = self.neutral()
        lo, hi = self.lower_limit, self.upper_limit
        finite = np.isfinite(lo) & np.isfinite(hi) & (hi > lo) & (hi - lo < 1e6)
        for j, kind in zip(self._joints, self.joint_types):
            if kind in ("revolute", "prismatic"):
                i = j.idx_q
                if finite[i]:
                    q[i] = 0.5 * (lo[i] + hi[i])
        return q

    def difference(self, q1: Array, q0: Array) -> Array:
        """Tangent vector from q0 to q1, i.e. q1 ⊖ q0, shape (nv,)."""
        return np.array(pin.difference(self.model, np.asarray(q0, float), np.asarray(q1, float)))

    def integrate(self, q: Array, v: Array, dt: float = 1.0) -> Array:
        """Configuration reached from q moving at velocity v for dt seconds, shape (nq,)."""
        return np.array(pin.integrate(self.model, np.asarray(q, float),
                                      np.asarray(v, float) * dt))

    def random_configuration(self, rng: np.random.Generator) -> Array:
        """A configuration drawn uniformly within the joint ranges (continuous: any angle)."""
        q = self.neutral()
        lo, hi = self.lower_limit, self.upper_limit
        for j, kind in zip(self._joints, self.joint_types):
            i = j.idx_q
            if kind == "continuous":
                a = rng.uniform(-np.pi, np.pi)
                q[i:i + 2] = (np.cos(a), np.sin(a))
            elif kind in ("revolute", "prismatic"):
                a, b = lo[i], hi[i]
                if not (np.isfinite(a) and np.isfinite(b) and b > a and b - a < 1e6):
                    a, b = -np.pi, np.pi
                q[i] = rng.uniform(a, b)
        return q

    # --- dynamics ---------------------------------------------------------------------
    def terms(self, q: Array, dq: Array) -> DynamicsTerms:
        """M, C, G at (q, q̇) as read-only copies (safe to keep)."""
        q = np.array(q, dtype=float)
        dq = np.array(dq, dtype=float)
        self._check_shapes(q, dq)
        M, C, G = self.compute_mcg(q, dq)
        for a in (q, dq, M, C, G):
            a.setflags(write=False)
        return DynamicsTerms(q, dq, M, C, G)

    def compute_mcg(self, q: Array, dq: Array) -> tuple[Array, Array, Array]:
        """M (symmetric), C and G as fresh arrays; no input checks (the simulator's hot path)."""
        m, d = self.model, self.data
        return pin.crba(m, d, q), self.coriolis(m, d, q, dq), pin.computeGeneralizedGravity(m, d, q)

    def forward_dynamics(self, q: Array, dq: Array, tau: Array) -> Array:
        r""":math:`\ddot q = M^{-1}(\tau - C\dot q - G)` by ABA [rad/s^2]."""
        return self.aba(self.model, self.data, q, dq, tau)

    def inverse_dynamics(self, q: Array, dq: Array, a: Array) -> Array:
        r""":math:`\tau = M\ddot q + C\dot q + G` by the recursive Newton-Euler algorithm [N m]."""
        return pin.rnea(self.model, self.data, q, dq, a)

    def frame_id(self, name: str) -> int:
        """Index of a frame by name.

        Raises:
            ModelLoadError: no such frame; the message lists the body frames.
        """
        if not self.model.existFrame(name):
            bodies = [f.name for f in self.model.frames if f.type == pin.FrameType.BODY]
            raise ModelLoadError(f"frame {name!r} is not in the model; body frames: "
                                 f"{', '.join(bodies)}", self.source)
        return int(self.model.getFrameId(name))

    def default_ee_frame(self) -> str:
        """The registered end-effector frame, or the last body frame of the model."""
        if self.entry is not None and self.entry.ee_frame and \
                self.model.existFrame(self.entry.ee_frame):
            return self.entry.ee_frame
        bodies = [f.name for f in self.model.frames if f.type == pin.FrameType.BODY]
        return bodies[-1]

    def geometry(self, kind: str = "visual", text: str | None = None) -> pin.GeometryModel:
        """The ``visual`` or ``collision`` GeometryModel of the simulated model.

        Args:
            kind: ``"visual"`` or ``"collision"``.
            text: URDF text to read the geometry from instead of the model's own (the viewer
                passes a copy whose mesh names it has resolved); same links and joints.

        Raises:
            ModelLoadError: Pinocchio cannot build it (e.g. a mesh file it cannot read).
        """
        if kind in self._geometry_models:
            return self._geometry_models[kind]
        if self._geometry_base is None:
            return pin.GeometryModel()
        gtype = pin.VISUAL if kind == "visual" else pin.COLLISION
        try:
            geom = pin.buildGeomFromUrdfString(
                self._geometry_base, text if text is not None else self._geometry_text, gtype,
                package_dirs=[str(p) for p in self.package_dirs])
        except (ValueError, RuntimeError) as exc:
            raise ModelLoadError(f"cannot build the {kind} geometry: {exc}",
                                 self.source) from exc
        if self._reduce_geometry:
            ids = [self._geometry_base.getJointId(n) for n in self._reduce_geometry]
            _, geom = pin.buildReducedModel(self._geometry_base, geom, ids, self._reference_q)
        return geom

    @functools.cached_property
    def kinematics_text(self) -> str | None:
        """The URDF as given, with mimic chains pointed at their independent leader.

        What an independent URDF reader (yourdfpy, in ``atc-sim check``) should see: it does
        not follow a mimic of a mimic.
        """
        if self.urdf_text is None or not any(
                m.leader != _direct_leader(m, self.urdf_text) for m in self._chains):
            return self.urdf_text
        root = urdf_text.parse(self.urdf_text)
        urdf_text.resolve_mimic_chains(root, self._chains)
        return urdf_text.serialize(root)

    @property
    def geometry_text(self) -> str | None:
        """The URDF text the geometry is built from (None for a Pinocchio model)."""
        return self._geometry_text

    def dynamics_checksum(self) -> str:
        """SHA-256 of the dynamic parameters actually simulated: every body's mass, centre of
        mass and rotational inertia, the joint placements and gravity (16 significant digits).
        """
        rows = [f"g {self.gravity:.16e}"]
        for j in range(1, self.model.njoints):
            inertia, placement = self.model.inertias[j], self.model.jointPlacements[j]
            values = [inertia.mass, *inertia.lever, *np.asarray(inertia.inertia).ravel(),
                      *np.asarray(placement.homogeneous).ravel()]
            rows.append(" ".join(f"{float(x):.16e}" for x in values))
        return hashlib.sha256("\n".join(rows).encode()).hexdigest()

    def with_model(self, model: pin.Model, source: str | None = None) -> "RobotModel":
        """The same robot (URDF, frames, locked joints, geometry) with other dynamic
        parameters: the simulated plant when it differs from the model (``[plant]``).
        """
        derived = copy.copy(self)
        derived.model = model
        derived.data = model.createData()
        derived.source = source or self.source
        return derived

    def _check_shapes(self, q: Array, dq: Array) -> None:
        if q.shape != (self.nq,) or dq.shape != (self.nv,):
            raise ModelLoadError(
                f"expected q of shape ({self.nq},) and dq of shape ({self.nv},), "
                f"got {q.shape} and {dq.shape}", self.name)

    def __repr__(self) -> str:
        return (f"RobotModel({self.name!r}, nq={self.nq}, nv={self.nv}, "
                f"locked={list(self.locked_joints)})")


def crba_forward_dynamics(model: pin.Model, data: pin.Data, q: Array, v: Array,
                          tau: Array) -> Array:
    r""":math:`\ddot q = M(q)^{-1}(\tau - C(q,\dot q)\dot q - G(q))` by CRBA, RNEA and a solve.

    The forward dynamics of models with mimic joints, which Pinocchio's ABA does not support
    (its CRBA and RNEA do: they return M and the bias in the independent coordinates).
    """
    M = pin.crba(model, data, q)
    return np.linalg.solve(M, tau - pin.nonLinearEffects(model, data, q, v))


class MimicCoriolis:
    r"""The Coriolis matrix of a model with mimic joints, from the same URDF without them.

    With the mimic joints made independent (the *expanded* model, velocity
    :math:`\dot q_e = E \dot q`, E constant: identity rows for independent joints, the
    multiplier in the leader's column for a follower), the reduced Lagrangian gives
    :math:`M = E^T M_e E` and the valid Coriolis matrix :math:`C = E^T C_e(q_e, E\dot q) E`
    (:math:`\dot M = C + C^T` and :math:`C\dot q` equals the RNEA bias). Pinocchio 4.1's
    ``computeCoriolisMatrix`` on a mimic model satisfies neither (``atc-sim check`` measures
    both), so this is used instead.
    """

    def __init__(self, model: pin.Model, expanded: pin.Model) -> None:
        self.expanded = expanded
        self._data = expanded.createData()
        self.E = np.zeros((expanded.nv, model.nv))
        self._q_map: list[tuple[int, int, int, float, float]] = []  # (qe, q, nq, a, b)
        for joint_id in range(1, model.njoints):
            joint = model.joints[joint_id]
            target = expanded.joints[expanded.getJointId(model.names[joint_id])]
            if joint.shortname() == "JointModelMimic":
                k = model.mimicking_joints.tolist().index(joint_id)
                leader = model.joints[model.mimicked_joints[k]]
                a, b = _mimic_coefficients(joint)
                self.E[target.idx_v, leader.idx_v] = a
                self._q_map.append((target.idx_q, leader.idx_q, 1, a, b))
            else:
                for i in range(joint.nv):
                    self.E[target.idx_v + i, joint.idx_v + i] = 1.0
                self._q_map.append((target.idx_q, joint.idx_q, joint.nq, 1.0, 0.0))

    def expand(self, q: Array) -> Array:
        """The expanded model's configuration at q (followers at a q_leader + b)."""
        qe = np.zeros(self.expanded.nq)
        for qe_i, q_i, n, a, b in self._q_map:
            qe[qe_i:qe_i + n] = a * q[q_i:q_i + n] + b
        return qe

    def __call__(self, model: pin.Model, data: pin.Data, q: Array, v: Array) -> Array:
        Ce = pin.computeCoriolisMatrix(self.expanded, self._data, self.expand(q), self.E @ v)
        return self.E.T @ Ce @ self.E


def _mimic_coefficients(joint: pin.JointModel) -> tuple[float, float]:
    """Multiplier and offset of a Pinocchio mimic joint."""
    extracted = joint.extract()
    return float(extracted.scaling), float(extracted.offset)


def _direct_leader(mimic: Mimic, text: str) -> str:
    """The joint a follower's ``<mimic>`` names in the text (before chains are resolved)."""
    for joint in urdf_text.parse(text).findall("joint"):
        if joint.get("name") == mimic.joint:
            element = joint.find("mimic")
            return element.get("joint", "") if element is not None else ""
    return ""


SINGULAR_RTOL = 1e-12
"""A mass matrix with lambda_min <= SINGULAR_RTOL lambda_max at home is refused as singular."""

URDF_TEXT_SOURCE = IN_MEMORY
PINOCCHIO_SOURCE = "<pinocchio.Model>"


def load_robot(source: str | Path | pin.Model, *, lock: Sequence[str] | None = None,
               gravity: float | None = None, strict: bool = False,
               repair_inertia: bool = False, package_dirs: Sequence[str | Path] = (),
               visual_model: pin.GeometryModel | None = None,
               collision_model: pin.GeometryModel | None = None,
               allow_bad_inertia: bool | None = None) -> RobotModel:
    """Load a registered robot, a URDF file or text, or a Pinocchio model.

    A URDF is validated first (:mod:`arbitrary_time.urdf_validation`): errors raise, defects
    load and are listed in ``RobotModel.defects`` and issued once each as a
    :class:`~arbitrary_time.exceptions.URDFDefectWarning`. Mimic joints follow their leader
    (Pinocchio mimic joints: no coordinate of their own).

    Args:
        source: a registered name (see ``atc-sim list``), a path to a ``.urdf`` file, URDF
            text (a string starting with ``<``), or a ``pinocchio.Model`` (fixed base).
        lock: joint names to freeze (at the neutral posture); None takes the registered
            default (e.g. Panda's fingers), () locks nothing. Locking a mimicked joint locks
            its followers too, at their offset.
        gravity: magnitude of gravity along -z [m/s^2]; None takes the registered value, 9.81
            (a Pinocchio model keeps its own unless given).
        strict: refuse URDF defects too (after repairs, if any).
        repair_inertia: make every defective inertia consistent (see
            :mod:`arbitrary_time.inertia_repair`); the changes are in ``RobotModel.repairs``.
        package_dirs: folders that resolve ``package://`` mesh names, tried first.
        visual_model: visual geometry of a Pinocchio model ``source``.
        collision_model: collision geometry of a Pinocchio model ``source``.
        allow_bad_inertia: retired (defects load by default); a DeprecationWarning.

    Raises:
        ModelLoadError: unknown name, unreadable or invalid URDF (``URDFValidationError``),
            floating base, a mass matrix singular at home, unknown joint in ``lock``.
    """
    if allow_bad_inertia is not None:
        warnings.warn("allow_bad_inertia is retired: inertia defects load by default and "
                      "strict=True refuses them", DeprecationWarning, stacklevel=2)
    extra_dirs = [Path(os.path.realpath(Path(d).expanduser())) for d in package_dirs]
    options = {"lock": None if lock is None else list(lock), "gravity": gravity,
               "strict": bool(strict), "repair_inertia": bool(repair_inertia),
               "package_dirs": [str(d) for d in extra_dirs]}
    if isinstance(source, pin.Model):
        robot = _from_pinocchio(source, lock=lock, gravity=gravity, strict=strict,
                                geometry={k: g for k, g in (("visual", visual_model),
                                                            ("collision", collision_model))
                                          if g is not None}, options=options)
        robot.actuation = "model"
        _check_home_mass_matrix(robot)
        return robot
    entry, path, data, dirs = _locate(source)
    report = validate_urdf(path if path is not None else data)
    data = report.data
    repairs = repair_defects(report) if repair_inertia else ()
    repaired = {r.link for r in repairs}
    remaining = tuple(d for d in report.defects if d.link not in repaired)
    if strict:
        refuse_defects(remaining)
    where = str(path) if path is not None else URDF_TEXT_SOURCE
    names = list(entry.lock if (entry and lock is None) else (lock or ()))
    unknown = [n for n in names if report.joint_types.get(n, "fixed") == "fixed"]
    if unknown:
        moving = [n for n, t in report.joint_types.items() if t != "fixed"]
        raise ModelLoadError(f"cannot lock unknown joint(s) {unknown}; joints: "
                             f"{', '.join(moving)}", where)
    for mimic in report.mimics:  # a locked leader freezes its followers
        if mimic.leader in names and mimic.joint not in names:
            names.append(mimic.joint)
    mimics = tuple(m for m in report.mimics if m.joint not in names)
    undriven = undriven_joints(report, names)
    if undriven and strict:
        raise ModelLoadError(undriven_message(undriven), where)
    root = urdf_text.parse(data)
    urdf_text.set_inertias(root, {r.link: (r.mass_after, np.array(r.inertia_after))
                                  for r in repairs})
    urdf_text.resolve_mimic_chains(root, mimics)
    reduce = names
    if mimics and names:  # Pinocchio cannot reduce a model with mimic joints: freeze in text
        leaders = {m.joint: m for m in report.mimics}
        urdf_text.freeze_joints(root, {n: leaders[n].offset if n in leaders
                                       and leaders[n].leader in names else 0.0
                                       for n in names})
        reduce = []
    text = urdf_text.serialize(root)
    full = _build(text, bool(mimics), where)
    g = gravity if gravity is not None else (entry.gravity if entry else GRAVITY)
    full.gravity.linear = np.array([0.0, 0.0, -float(g)])
    model, q_ref = full, np.array(pin.neutral(full))
    for mimic in report.mimics:  # a frozen follower of a frozen leader sits at its offset
        if mimic.joint in reduce and mimic.leader in reduce:
            q_ref[full.joints[full.getJointId(mimic.joint)].idx_q] = mimic.offset
    if reduce:
        model = pin.buildReducedModel(full, [full.getJointId(n) for n in reduce], q_ref)
        model.gravity.linear = np.array([0.0, 0.0, -float(g)])
    robot = RobotModel(
        model, source=entry.name if entry else where, urdf_path=path,
        urdf_text=data.decode("utf-8"), package_dirs=[*extra_dirs, *dirs], locked=names,
        entry=entry, geometry_base=full, geometry_text=text, reduce_geometry=reduce,
        reference_q=q_ref, checksum=hashlib.sha256(data).hexdigest(), defects=report.defects,
        repairs=repairs, mimics=mimics, load_options=options, chains=report.mimics,
        expanded=_build(text, False, where) if mimics else None)
    if report.transmitted is not None:
        robot.actuation = "partial" if undriven else "transmission"
    robot.undriven_joints = undriven
    _check_home_mass_matrix(robot)
    for defect in remaining:
        warnings.warn(str(defect), URDFDefectWarning, stacklevel=2)
    if undriven:
        warnings.warn(undriven_message(undriven), URDFDefectWarning, stacklevel=2)
    return robot


def undriven_joints(report: ValidationReport, locked: Sequence[str]) -> tuple[str, ...]:
    """The moving joints that the URDF's ``<transmission>`` elements leave out (none when the
    URDF has no ``<transmission>``; locked joints and mimic followers are not counted).
    """
    if report.transmitted is None:
        return ()
    followers = {m.joint for m in report.mimics}
    return tuple(n for n, kind in report.joint_types.items() if kind != "fixed"
                 and n not in locked and n not in followers and n not in report.transmitted)


def undriven_message(joints: Sequence[str]) -> str:
    """What a joint without ``<transmission>`` means for the method, and the fixes."""
    names = ", ".join(repr(n) for n in joints)
    return (f"joint(s) {names} have no <transmission> while other joints do: they are "
            "simulated as driven; if they are passive the method does not apply (the "
            "observer and Eq. (15) put a torque on every joint, so it needs full actuation): "
            f"--lock {' '.join(joints)} holds them at 0, --strict refuses the URDF")


def _locate(source: str | Path) -> tuple[RobotEntry | None, Path | None, bytes, list[Path]]:
    """Registered entry, URDF file, URDF bytes (text sources) and default package dirs."""
    text = str(source)
    if isinstance(source, str) and text.lstrip().startswith("<"):
        return None, None, text.encode("utf-8"), []
    if text in ROBOTS:
        entry, path, package_dirs = resolve_robot(text)
        return entry, path, b"", list(package_dirs)
    path = Path(text).expanduser()
    problem = path_problem(path, "URDF file")
    if problem:
        if path.suffix.lower() != ".urdf" and "/" not in text:
            resolve_robot(text)  # raises with the registered names
        raise ModelLoadError(problem, str(path))
    path = path.resolve()
    return None, path, b"", list(path.parents[:4])  # its folder and three parents


def _build(text: str, mimic: bool, where: str) -> pin.Model:
    """Pinocchio's model of validated URDF text (mimic joints as Pinocchio mimic joints)."""
    try:
        with native_stderr() as urdfdom:  # its C++ messages go into the error, not the terminal
            full = pin.buildModelFromXML(text, mimic=mimic)
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with C++ text
        hint = ""
        if mimic and "mimic" in str(exc).lower():
            hint = " (Pinocchio needs every mimicked joint to come before its followers in " \
                   "the kinematic tree)"
        said = f"; urdfdom: {urdfdom[0]}" if urdfdom and urdfdom[0] else ""
        raise ModelLoadError(f"Pinocchio could not build the model: {exc}{hint}{said}",
                             where) from exc
    _check_joints(full, where)
    return full


def _check_joints(model: pin.Model, where: str) -> None:
    """A fixed-base arm with at least one moving joint."""
    for j in model.joints[1:]:
        if j.shortname() in ("JointModelFreeFlyer", "JointModelSpherical",
                             "JointModelSphericalZYX"):
            raise ModelLoadError("floating-base or spherical root joints are not supported; "
                                 "this toolkit controls fixed-base arms", where)
    if model.nv == 0:
        raise ModelLoadError("the URDF has no moving joint", where)


def _check_home_mass_matrix(robot: RobotModel) -> None:
    """Refuse a joint-space mass matrix that is singular (or not finite) at the home posture.

    Raises:
        URDFValidationError: naming the joint whose direction carries the smallest eigenvalue.
    """
    where = str(robot.urdf_path) if robot.urdf_path is not None else robot.source
    if robot.nv == 0:
        raise ModelLoadError("every joint is locked (nv = 0): there is nothing to control",
                             where)
    M = pin.crba(robot.model, robot.data, robot.home())
    if not np.all(np.isfinite(M)):
        raise URDFValidationError("the mass matrix at the home posture is not finite", where)
    w, vectors = np.linalg.eigh(0.5 * (M + M.T))
    if w[0] <= SINGULAR_RTOL * max(abs(w[-1]), np.finfo(float).tiny):
        joint = robot.joint_names[int(np.argmax(np.abs(vectors[:, 0])))]
        raise URDFValidationError(
            f"the joint-space mass matrix is singular at the home posture (smallest / largest "
            f"eigenvalue {w[0] / max(abs(w[-1]), np.finfo(float).tiny):.3g}): accelerating "
            f"joint {joint!r} moves no inertia", where, joint)


def _from_pinocchio(model: pin.Model, *, lock: Sequence[str] | None, gravity: float | None,
                    strict: bool, geometry: dict[str, pin.GeometryModel],
                    options: dict[str, Any]) -> RobotModel:
    """A RobotModel of an existing Pinocchio model (copied; bodies checked like URDF links)."""
    full = pin.Model(model)
    _check_joints(full, PINOCCHIO_SOURCE)
    if any(j.shortname() == "JointModelMimic" for j in full.joints[1:]):
        raise ModelLoadError("a pinocchio.Model with mimic joints is not accepted (its Coriolis "
                             "matrix needs the model without them); load its URDF instead",
                             PINOCCHIO_SOURCE)
    if gravity is not None:
        full.gravity.linear = np.array([0.0, 0.0, -float(gravity)])
    defects = _body_findings(full)
    if strict:
        refuse_defects(defects)
    names = list(lock or ())
    unknown = [n for n in names if not full.existJointName(n) or n == "universe"]
    if unknown:
        raise ModelLoadError(f"cannot lock unknown joint(s) {unknown}; joints: "
                             f"{', '.join(full.names[1:])}", PINOCCHIO_SOURCE)
    q_ref = np.array(pin.neutral(full))
    reduced = full
    if names:
        ids = [full.getJointId(n) for n in names]
        if geometry:
            reduced, geoms = pin.buildReducedModel(full, list(geometry.values()), ids, q_ref)
            geometry = dict(zip(geometry, geoms))
        else:
            reduced = pin.buildReducedModel(full, ids, q_ref)
    serialized = full.saveToString().encode("utf-8")
    robot = RobotModel(
        reduced, source=PINOCCHIO_SOURCE, urdf_path=None, urdf_text=None, package_dirs=[],
        locked=names, entry=None, geometry_base=None, geometry_text=None, reduce_geometry=(),
        reference_q=q_ref, checksum=hashlib.sha256(serialized).hexdigest(), defects=defects,
        load_options=options, geometry_models=geometry)
    for defect in defects:
        warnings.warn(str(defect), URDFDefectWarning, stacklevel=3)
    return robot


def _body_findings(model: pin.Model) -> tuple[Defect, ...]:
    """Errors and defects of a Pinocchio model's bodies, graded like URDF moving bodies.

    Raises:
        URDFValidationError: a body with mass <= 0 or a negative principal moment.
    """
    defects = []
    for joint_id in range(1, model.njoints):
        name, body = model.names[joint_id], model.inertias[joint_id]
        if model.joints[joint_id].nv == 0 and model.joints[joint_id].shortname() != \
                "JointModelMimic":
            continue
        if not body.mass > 0:
            raise URDFValidationError(f"the body moved by joint {name!r} has mass "
                                      f"{body.mass:g} kg; a moving body needs mass > 0",
                                      PINOCCHIO_SOURCE, name)
        moments = np.linalg.eigvalsh(body.inertia)
        scale = 1e-12 * max(abs(float(moments.sum())), float(np.abs(moments).max()))
        body_text = f"the body moved by joint {name!r}"
        if moments[0] < -scale:
            raise URDFValidationError(f"{body_text} has a negative principal moment "
                                      f"({', '.join(f'{m:.6g}' for m in moments)} kg m^2)",
                                      PINOCCHIO_SOURCE, name)
        if moments[0] <= scale:
            defects.append(Defect(PINOCCHIO_SOURCE, name, None, "inertia is not positive "
                                  "definite", f"{body_text} is a point mass or thin rod",
                                  "semidefinite", name))
        elif moments[0] + moments[1] < moments[2] * (1 - 1e-9):
            defects.append(Defect(PINOCCHIO_SOURCE, name, None, "principal moments violate "
                                  "the triangle inequality", f"{body_text} is simulated with "
                                  "them as written", "triangle", name))
    return tuple(defects)
