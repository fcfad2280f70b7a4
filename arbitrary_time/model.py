"""RobotModel: a URDF arm as a Pinocchio model, with M, C, G and configuration-space arithmetic."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import NamedTuple, Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .exceptions import ModelLoadError
from .robots import GRAVITY, ROBOTS, RobotEntry, resolve_robot
from .urdf_validation import validate_urdf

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
        v: joint velocity, shape (nv,) [rad/s or m/s].
        M: joint-space inertia matrix, symmetric, shape (nv, nv) [kg m^2].
        C: Coriolis matrix with :math:`\dot M = C + C^T`, shape (nv, nv) [kg m^2/s].
        G: generalized gravity, shape (nv,) [N m].
    """

    q: Array
    v: Array
    M: Array
    C: Array
    G: Array

    @property
    def p(self) -> Array:
        r"""Generalized momentum :math:`p = M \dot q`, shape (nv,) [kg m^2/s]."""
        return self.M @ self.v


class RobotModel:
    """A fixed-base arm loaded from URDF, with the dynamics the observers and controllers need.

    Build one with :func:`load_robot`. The Pinocchio ``model`` is treated as immutable; each
    RobotModel owns one ``data`` workspace, so use one RobotModel per thread.
    """

    def __init__(self, model: pin.Model, *, source: str, urdf_path: Path,
                 package_dirs: Sequence[Path], locked: Sequence[str], entry: RobotEntry | None,
                 full_model: pin.Model, reference_q: Array) -> None:
        self.model = model
        self.data = model.createData()
        self.source = source
        self.urdf_path = urdf_path
        self.package_dirs = [Path(p) for p in package_dirs]
        self.locked_joints = tuple(locked)
        self.entry = entry
        self._full_model = full_model
        self._reference_q = reference_q
        self.joint_names: tuple[str, ...] = tuple(model.names[1:])
        self.joint_types: tuple[str, ...] = tuple(
            _JOINT_KINDS.get(j.shortname(), j.shortname()) for j in model.joints[1:]
        )
        self.is_vector_space = model.nq == model.nv
        self.checksum = hashlib.sha256(urdf_path.read_bytes()).hexdigest()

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
        for j, kind in zip(self.model.joints[1:], self.joint_types):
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
        for j, kind in zip(self.model.joints[1:], self.joint_types):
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
    def terms(self, q: Array, v: Array) -> DynamicsTerms:
        """M, C, G at (q, v) as read-only copies (safe to keep)."""
        q = np.array(q, dtype=float)
        v = np.array(v, dtype=float)
        self._check_shapes(q, v)
        M, C, G = self.compute_mcg(q, v)
        for a in (q, v, M, C, G):
            a.setflags(write=False)
        return DynamicsTerms(q, v, M, C, G)

    def compute_mcg(self, q: Array, v: Array) -> tuple[Array, Array, Array]:
        """M (symmetric), C and G as fresh arrays; no input checks (the simulator's hot path)."""
        m, d = self.model, self.data
        return pin.crba(m, d, q), pin.computeCoriolisMatrix(m, d, q, v), \
            pin.computeGeneralizedGravity(m, d, q)

    def forward_dynamics(self, q: Array, v: Array, tau: Array) -> Array:
        r""":math:`\ddot q = M^{-1}(\tau - C\dot q - G)` by ABA [rad/s^2]."""
        return pin.aba(self.model, self.data, q, v, tau)

    def inverse_dynamics(self, q: Array, v: Array, a: Array) -> Array:
        r""":math:`\tau = M\ddot q + C\dot q + G` by the recursive Newton-Euler algorithm [N m]."""
        return pin.rnea(self.model, self.data, q, v, a)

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

    def visual_model(self) -> pin.GeometryModel:
        """Visual geometry of the (reduced) model, meshes resolved from the package dirs."""
        geom = pin.buildGeomFromUrdf(self._full_model, str(self.urdf_path), pin.VISUAL,
                                     package_dirs=[str(p) for p in self.package_dirs])
        if self.locked_joints:
            ids = [self._full_model.getJointId(n) for n in self.locked_joints]
            _, geom = pin.buildReducedModel(self._full_model, geom, ids, self._reference_q)
        return geom

    def _check_shapes(self, q: Array, v: Array) -> None:
        if q.shape != (self.nq,) or v.shape != (self.nv,):
            raise ModelLoadError(
                f"expected q of shape ({self.nq},) and v of shape ({self.nv},), "
                f"got {q.shape} and {v.shape}", self.name)

    def __repr__(self) -> str:
        return (f"RobotModel({self.name!r}, nq={self.nq}, nv={self.nv}, "
                f"locked={list(self.locked_joints)})")


def load_robot(source: str | Path, *, lock: Sequence[str] | None = None,
               gravity: float | None = None, allow_bad_inertia: bool = False) -> RobotModel:
    """Load a registered robot or a URDF file.

    Args:
        source: a registered name (see ``atc-sim list``) or a path to a ``.urdf`` file.
        lock: joint names to freeze (at the neutral/home posture); None takes the registered
            default (e.g. Panda's fingers), () locks nothing.
        gravity: magnitude of gravity along -z [m/s^2]; None takes the registered value, 9.81.
        allow_bad_inertia: downgrade inertia checks to warnings (explicit opt-in).

    Raises:
        ModelLoadError: unknown name, unreadable or invalid URDF, floating base, unknown joint
            in ``lock``.
    """
    entry: RobotEntry | None = None
    text = str(source)
    if text in ROBOTS:
        entry, path, package_dirs = resolve_robot(text)
    else:
        path = Path(text).expanduser()
        if not path.is_file():
            if path.suffix.lower() != ".urdf" and "/" not in text:
                resolve_robot(text)  # raises with the registered names
            raise ModelLoadError("URDF file not found", str(path))
        path = path.resolve()
        package_dirs = [path.parent, *path.parents[:3]]
    validate_urdf(path, allow_bad_inertia=allow_bad_inertia)
    try:
        full = pin.buildModelFromUrdf(str(path))
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with C++ text
        raise ModelLoadError(f"Pinocchio could not build the model: {exc}", str(path)) from exc
    for j in full.joints[1:]:
        if j.shortname() in ("JointModelFreeFlyer", "JointModelSpherical",
                             "JointModelSphericalZYX"):
            raise ModelLoadError("floating-base or spherical root joints are not supported; "
                                 "this toolkit controls fixed-base arms", str(path))
    if full.nv == 0:
        raise ModelLoadError("the URDF has no moving joint", str(path))
    g = gravity if gravity is not None else (entry.gravity if entry else GRAVITY)
    full.gravity.linear = np.array([0.0, 0.0, -float(g)])
    names = list(entry.lock if (entry and lock is None) else (lock or ()))
    unknown = [n for n in names if not full.existJointName(n) or n == "universe"]
    if unknown:
        raise ModelLoadError(f"cannot lock unknown joint(s) {unknown}; joints: "
                             f"{', '.join(full.names[1:])}", str(path))
    q_ref = np.array(pin.neutral(full))
    model = full
    if names:
        ids = [full.getJointId(n) for n in names]
        model = pin.buildReducedModel(full, ids, q_ref)
        model.gravity.linear = np.array([0.0, 0.0, -float(g)])
    return RobotModel(model, source=entry.name if entry else str(path), urdf_path=path,
                      package_dirs=package_dirs, locked=names, entry=entry, full_model=full,
                      reference_q=q_ref)
