r"""The simulated arm (the truth) as it differs from the model the observer and controller use.

The ``[plant]`` section of a configuration changes only the plant that is integrated; the
observer and the controller keep the nominal model. Per body :math:`j` (one per moving joint)
with mass :math:`m_j`, centre of mass :math:`c_j` and rotational inertia :math:`I_j` about it:

.. math::
    m_j' = s_j m_j, \qquad c_j' = c_j + \Delta c_j, \qquad
    I_j' = \kappa_j\, s_j\, I_j \quad (\text{uniform density scaling, then } \kappa),

plus an optional point payload :math:`m_p` at an offset from a frame. Joint friction enters
the plant's forward dynamics only (the controller never sees it):

.. math::
    \tau_f = -b\,\dot q - f_c \tanh(\dot q / v_s),

the Coulomb term smoothed by :math:`\tanh` with velocity scale :math:`v_s` (``coulomb_velocity``):
within :math:`|\dot q| < v_s` it is a steep viscous ramp of slope :math:`f_c / v_s`, beyond
:math:`3 v_s` it is :math:`\pm f_c` to within 1 %. Defaults change nothing: the plant is then the
model itself, bit for bit.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from .exceptions import ConfigError, ParameterError
from .model import RobotModel, load_robot
from .parameters import Params, param
from .urdf_validation import MAX_INERTIA, MAX_LENGTH, MAX_MASS, MIN_BODY_MASS

if TYPE_CHECKING:
    import pinocchio as pin
else:
    from .lazy_import import pin

OWNER = "plant"
MIN_SCALE, MAX_SCALE = 1e-6, 1e6  # mass_scale and inertia_scale factors


class PlantParams(Params):
    """How the simulated arm differs from the controller's model (defaults: not at all)."""

    owner = OWNER
    urdf: str = param("", doc="a different robot (registered name or URDF path) as the plant; "
                              "same joints required ('' = the model's robot)")
    mass_scale: tuple = param((1.0,), "positive", "",
                              "factor on every body's mass (1 value or one per moving body)")
    inertia_scale: tuple = param((1.0,), "positive", "",
                                 "extra factor on rotational inertia (1 value or one per body)")
    com_offset: tuple = param((0.0, 0.0, 0.0), "any", "m",
                              "shift of every body's centre of mass in its frame (3 values, "
                              "or 3 per body)")
    payload_mass: float = param(0.0, "nonneg", "kg", "point mass carried at payload_frame")
    payload_offset: tuple = param((0.0, 0.0, 0.0), "any", "m",
                                  "payload position in payload_frame")
    payload_frame: str = param("", doc="frame carrying the payload ('' = end effector)")
    viscous_friction: tuple = param((0.0,), "nonneg", "N m s/rad",
                                    "viscous joint friction b (1 or nv values)")
    coulomb_friction: tuple = param((0.0,), "nonneg", "N m",
                                    "Coulomb joint friction f_c (1 or nv values)")
    coulomb_velocity: float = param(1e-3, "positive", "rad/s",
                                    "smoothing v_s of the Coulomb term f_c tanh(v / v_s)")
    damping: str = param("none", doc="'urdf' adds the plant URDF's <dynamics damping, friction> "
                                     "to viscous_friction and coulomb_friction",
                         choices=("none", "urdf"))
    # --- the engine (extension; see arbitrary_time.mujoco_plant and paper-notes §15) ---
    engine: str = param("pinocchio", doc="physics engine integrating the plant: 'pinocchio' "
                        "(ABA + our RK4) or 'mujoco' (needs pip install "
                        "\"arbitrary-time[mujoco]\")", choices=("pinocchio", "mujoco"))
    mjcf: str = param("", doc="engine 'mujoco': an MJCF file as the plant (its joints matched "
                      "to the model's by name; '' = compiled from the plant's URDF)")
    mujoco_integrator: str = param("", doc="engine 'mujoco': MuJoCo's integrator ('' = the "
                                   "run's: rk4 -> RK4, semi_implicit_euler -> Euler)",
                                   choices=("", "rk4", "euler", "implicit", "implicitfast"))
    contact: str = param("engine", doc="engine 'mujoco', environment 'contact' kind 'plane': "
                         "'engine' puts the plane into MuJoCo's scene, 'environment' keeps "
                         "our penalty law (applied as a passive force)",
                         choices=("engine", "environment"))
    contact_friction: float = param(0.0, "nonneg", "", "engine contact: Coulomb friction "
                                    "coefficient mu between tool and surface")
    contact_impedance: float = param(0.01, "open01", "", "engine contact: MuJoCo's "
                                     "impedance d (solimp dmin = dmax); the contact's extra "
                                     "inertia is d/(1 - d) of the tool body's reference mass")
    contact_impratio: float = param(1e4, "positive", "", "engine contact: MuJoCo's "
                                    "impratio (friction rows' regulariser R_n / impratio; "
                                    "the stick is viscous, friction_damping x impratio)")
    contact_friction_damping: float = param(1.0, "positive", "N s/m", "engine contact: "
                                            "damping C_f of the friction rows (solreffriction;"
                                            " adds about mu C_f |v_t| to the normal force "
                                            "while sliding)")
    tool_radius: float = param(1e-3, "positive", "m", "engine contact: radius of the tool "
                               "sphere centred at the contact frame")

    def is_nominal(self) -> bool:
        """True when the plant is exactly the model (every default)."""
        return self == PlantParams()


class JointFriction:
    r"""Per-joint :math:`\tau_f = -b\dot q - f_c\tanh(\dot q/v_s)` [N m] (see the module).

    Attributes:
        b: viscous coefficients (nv,) [N m s/rad]; fc: Coulomb levels (nv,) [N m];
        vs: smoothing velocity [rad/s].
    """

    def __init__(self, b: np.ndarray, fc: np.ndarray, vs: float) -> None:
        self.b = np.ascontiguousarray(b, dtype=float)
        self.fc = np.ascontiguousarray(fc, dtype=float)
        self.vs = float(vs)

    def torque(self, v: np.ndarray) -> np.ndarray:
        """τ_f at joint velocity v, shape (nv,) [N m]."""
        return -self.b * v - self.fc * np.tanh(v / self.vs)

    def power(self, v: np.ndarray) -> float:
        """Power the friction removes from the arm, v · τ_f ≤ 0 [W]."""
        return float(np.dot(v, self.torque(v)))

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for the run's metadata."""
        return {"viscous": self.b.tolist(), "coulomb": self.fc.tolist(),
                "coulomb_velocity": self.vs}


@njit(cache=True)
def add_friction(v, b, fc, vs, out) -> None:
    """out += -b v - fc tanh(v / vs), elementwise (the plant's friction, compiled)."""
    for i in range(v.shape[0]):
        out[i] += -b[i] * v[i] - fc[i] * math.tanh(v[i] / vs)


def _per_body(values: tuple, name: str, n: int, width: int = 1) -> np.ndarray:
    """(n, width) array from one group of ``width`` values (broadcast) or n groups."""
    arr = np.asarray(values, dtype=float)
    if arr.size == width:
        return np.tile(arr, (n, 1))
    if arr.size != n * width:
        raise ParameterError(name, list(values), f"{width} or {n * width} values", OWNER)
    return arr.reshape(n, width)


def scaled_inertias(inertias: list[pin.Inertia], params: PlantParams,
                    names: list[str] | None = None) -> list[pin.Inertia]:
    """Each body's inertia with mass_scale, com_offset and inertia_scale applied (module
    docstring), one per moving body in order; a body driven out of the plausible range of
    mass, inertia or offset is refused (``names`` label the bodies in the message).
    """
    n = len(inertias)
    for name in ("mass_scale", "inertia_scale"):
        if not all(MIN_SCALE <= x <= MAX_SCALE for x in getattr(params, name)):
            raise ParameterError(name, list(getattr(params, name)),
                                 f"factors within [{MIN_SCALE:g}, {MAX_SCALE:g}]", OWNER)
    scale = _per_body(params.mass_scale, "mass_scale", n)[:, 0]
    kappa = _per_body(params.inertia_scale, "inertia_scale", n)[:, 0]
    shift = _per_body(params.com_offset, "com_offset", n, 3)
    out = []
    for i, (old, s, k, c) in enumerate(zip(inertias, scale, kappa, shift)):
        mass = s * old.mass
        if old.mass > 0 and not MIN_BODY_MASS <= mass <= MAX_MASS:
            label = names[i] if names else f"body {i + 1}"
            raise ParameterError("mass_scale", list(params.mass_scale),
                                 f"body masses within [{MIN_BODY_MASS:g}, {MAX_MASS:g}] kg "
                                 f"({label}: {mass:g} kg)", OWNER)
        if not np.all(np.abs(k * s * old.inertia) <= MAX_INERTIA):
            raise ParameterError("inertia_scale", list(params.inertia_scale),
                                 f"inertia components at most {MAX_INERTIA:g} kg m^2", OWNER)
        if not np.all(np.abs(c) <= MAX_LENGTH):
            raise ParameterError("com_offset", list(params.com_offset),
                                 f"offsets within ±{MAX_LENGTH:g} m", OWNER)
        out.append(pin.Inertia(mass, old.lever + c, k * s * old.inertia))
    return out


def build_plant(model: RobotModel, params: PlantParams,
                lock: Any = None, gravity: float | None = None
                ) -> tuple[RobotModel, JointFriction | None]:
    """The plant's RobotModel and its joint friction (None when there is none).

    With default parameters the model itself is returned (the plant is the model).

    Raises:
        ConfigError: a plant URDF with other joints, an unknown payload frame, bad counts.
    """
    _check_engine_keys(params)
    if params.is_nominal():
        return model, None
    base = model
    if params.urdf:
        base = load_robot(params.urdf, lock=lock, gravity=gravity)
        if base.joint_names != model.joint_names or base.nq != model.nq:
            raise ConfigError(f"the plant URDF has joints {list(base.joint_names)}, the model "
                              f"{list(model.joint_names)}; they must be the same", "plant.urdf")
    pm = pin.Model(base.model)
    if params.payload_frame and not pm.existFrame(params.payload_frame):
        raise ConfigError(f"unknown payload frame {params.payload_frame!r}; the robot's frames "
                          f"include {', '.join(f.name for f in list(pm.frames)[1:9])}",
                          "plant.payload_frame")
    if not np.all(np.abs(params.payload_offset) <= MAX_LENGTH):
        raise ParameterError("payload_offset", list(params.payload_offset),
                             f"offsets within ±{MAX_LENGTH:g} m", OWNER)
    if params.payload_mass > MAX_MASS:
        raise ParameterError("payload_mass", params.payload_mass, f"at most {MAX_MASS:g} kg",
                             OWNER)
    for j, inertia in enumerate(scaled_inertias(list(pm.inertias)[1:], params,
                                                list(pm.names)[1:]), start=1):
        pm.inertias[j] = inertia
    where = ""
    if params.payload_mass > 0:
        frame_name = params.payload_frame or base.default_ee_frame()
        frame = pm.frames[pm.getFrameId(frame_name)]
        at = frame.placement * pin.SE3(np.eye(3), np.asarray(params.payload_offset, float))
        point = pin.Inertia(params.payload_mass, np.zeros(3), np.zeros((3, 3)))
        joint = frame.parentJoint
        pm.inertias[joint] = pm.inertias[joint] + at.act(point)
        where = f" + {params.payload_mass:g} kg at {frame_name}"
    plant = base.with_model(pm, source=f"{base.source} (plant{where})")
    friction = _friction(plant, params)
    return plant, friction


ENGINE_KEYS = ("mjcf", "mujoco_integrator", "contact", "contact_friction", "contact_impedance",
               "contact_impratio", "contact_friction_damping", "tool_radius")


def _check_engine_keys(params: PlantParams) -> None:
    """MuJoCo's keys are refused with the Pinocchio plant (they would change nothing)."""
    if params.engine == "mujoco":
        return
    default = PlantParams()
    given = [k for k in ENGINE_KEYS if getattr(params, k) != getattr(default, k)]
    if given:
        raise ConfigError(f"plant key(s) {given} apply to engine = 'mujoco' only (this plant "
                          f"is {params.engine!r}); add engine=mujoco", "plant.engine")


def _friction(plant: RobotModel, params: PlantParams) -> JointFriction | None:
    nv = plant.nv
    b = _per_body(params.viscous_friction, "viscous_friction", nv)[:, 0]
    fc = _per_body(params.coulomb_friction, "coulomb_friction", nv)[:, 0]
    if params.damping == "urdf":
        b = b + np.asarray(plant.model.damping, float)
        fc = fc + np.asarray(plant.model.friction, float)
    if not (np.any(b) or np.any(fc)):
        return None
    return JointFriction(b, fc, params.coulomb_velocity)


def plant_metadata(plant: RobotModel, params: PlantParams,
                   friction: JointFriction | None) -> dict[str, Any]:
    """What the plant was: its parameters, its URDF and a checksum of its dynamics."""
    return {"params": params.to_dict(), "nominal": params.is_nominal(),
            "source": plant.source,
            "urdf": str(plant.urdf_path) if plant.urdf_path is not None else None,
            "urdf_sha256": plant.checksum, "dynamics_sha256": plant.dynamics_checksum(),
            "total_mass": plant.total_mass,
            "friction": friction.to_dict() if friction is not None else None}
