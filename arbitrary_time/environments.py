r"""Environments: the true external torque :math:`\tau_{ext}(t, q, \dot q)`, seen by the plant only.

Each environment writes its joint torque [N m] and keeps the last contact force in ``signals``
so the simulator logs it next to the estimate.
"""

from __future__ import annotations

import abc
from typing import Any, Mapping

import numpy as np
from numba import njit

from .block import Block, lookup
from .exceptions import ParameterError
from .lazy_import import pin
from .model import RobotModel
from .parameters import Params, param, per_joint
from .signals import Signals

ENV_NONE = 0
ENV_JOINT_SPRING = 1
ENV_PRESCRIBED = 2


@njit(cache=True)
def env_kernel_torque(kind, t, q, a, b, c, out) -> None:
    """The compiled environments: none; joint spring (qe = a, ke = b); prescribed torque
    (value = a, c = [profile 0/1/2 = constant/step/impulse, t0, width]).
    """
    n = out.shape[0]
    if kind == ENV_JOINT_SPRING:
        for i in range(n):
            d = q[i] - a[i]
            out[i] = b[i] * d if d >= 0.0 else 0.0
    elif kind == ENV_PRESCRIBED:
        on = c[0] == 0.0 or (t >= c[1] and (c[0] == 1.0 or t < c[1] + c[2]))
        for i in range(n):
            out[i] = a[i] if on else 0.0
    else:
        for i in range(n):
            out[i] = 0.0


class Environment(Block, abc.ABC):
    """Base class; subclasses implement :meth:`torque`.

    Environments that need no Pinocchio call also expose ``kernel = (kind, a, b, c)`` for
    :func:`env_kernel_torque`, which the plant's compiled RK4 stages evaluate directly.
    """

    kernel: tuple | None = None

    def __init__(self, model: RobotModel, params: Params | Mapping[str, Any] | None = None) -> None:
        super().__init__(model, params)
        self.signals = Signals(self.signal_spec())

    def signal_spec(self) -> list[tuple[str, int, bool]]:
        """(name, size, recorded) diagnostics of this environment."""
        return []

    @abc.abstractmethod
    def torque(self, t: float, q: np.ndarray, dq: np.ndarray, out: np.ndarray) -> None:
        """Write the external joint torque at (t, q, q̇) into ``out`` [N m]."""

    def reference_torque(self, t: float, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """The torque in plain numpy, as the model is written (the compiled kernel's twin).

        Required of environments with a compiled ``kernel``; the others' :meth:`torque` is
        plain numpy already, so this default calls it.
        """
        out = np.zeros(self.nv)
        self.torque(t, q, dq, out)
        return out


class NoContactParams(Params):
    """Free motion has no parameters."""

    owner = "environment.none"


class NoContact(Environment):
    """Free motion: τ_ext = 0."""

    name = "none"
    description = "free motion (tau_ext = 0)"
    Params = NoContactParams

    def __init__(self, model, params=None) -> None:
        super().__init__(model, params)
        z = np.zeros(self.nv)
        self.kernel = (ENV_NONE, z, z, np.zeros(3))

    def torque(self, t, q, dq, out) -> None:
        out[:] = 0.0

    def reference_torque(self, t, q, dq):
        return np.zeros(self.nv)


class JointSpringParams(Params):
    """The paper's environment (paper-notes §4); qe = () means the robot's home posture."""

    owner = "environment.joint_spring"
    ke: tuple = param((10.0,), "nonneg", "N m/rad", "stiffness per joint (1 or nv values)")
    qe: tuple = param((), "any", "rad", "contact position per joint; () = home posture")
    sign: str = param("restoring", doc="'paper': +ke (q - qe) as printed (pushes away from qe); "
                      "'restoring': -ke (q - qe), a wall pushing back", choices=("paper",
                                                                                 "restoring"))


class JointSpring(Environment):
    r""":math:`\tau_{ext,i} = \pm k_e (q_i - q_{e,i})` if :math:`q_i \ge q_{e,i}`, else 0.

    ``sign="paper"`` is the paper's sign as printed (paper-notes §4): the spring pushes away from qe
    (the paper's experiment uses it). The default, ``"restoring"``, is a one-sided wall at qe that
    pushes back: the paper's anti-restoring spring throws light joints (e.g. SO-100's wrist)
    to hundreds of rad/s before any observer has converged.
    """

    name = "joint_spring"
    description = "one-sided joint spring ke (q - qe) for q >= qe (sign='paper': the paper's)"
    Params = JointSpringParams

    def __init__(self, model, params=None) -> None:
        super().__init__(model, params)
        self.ke = per_joint(self.params.ke, "ke", self.nv, self.Params.owner) \
            * (1.0 if self.params.sign == "paper" else -1.0)
        qe = self.params.qe
        if not qe:
            self.qe = model.home()
        elif len(qe) == model.nq:
            self.qe = np.array(qe, dtype=float)
        else:
            raise ParameterError("qe", list(qe), f"() or {model.nq} values", self.Params.owner)
        self._vs = model.is_vector_space
        if self._vs:
            self.kernel = (ENV_JOINT_SPRING, self.qe, self.ke, np.zeros(3))

    def torque(self, t, q, dq, out) -> None:
        if self._vs:
            env_kernel_torque(ENV_JOINT_SPRING, t, q, self.qe, self.ke, self.qe, out)
        else:
            d = pin.difference(self.model.model, self.qe, q)
            np.multiply(self.ke, np.maximum(d, 0.0), out=out)

    def reference_torque(self, t, q, dq):
        """τ_ext,i = ±ke (q_i − qe,i) where q_i ≥ qe,i, else 0 (paper-notes §4)."""
        d = pin.difference(self.model.model, self.qe, q)
        return np.where(d >= 0.0, self.ke * d, 0.0)


class ContactParams(Params):
    """A penalty contact at an end-effector frame."""

    owner = "environment.contact"
    kind: str = param("plane", doc="a plane the frame cannot enter, a spring to an anchor, or "
                      "a prescribed force on the tool (a push)",
                      choices=("plane", "spring", "force"))
    frame: str = param("", doc="contact frame; '' = the robot's end effector")
    stiffness: float = param(1000.0, "nonneg", "N/m", "penalty stiffness")
    damping: float = param(10.0, "nonneg", "N s/m", "penalty damping (plane: law "
                           "'kelvin_voigt' only; spring)")
    law: str = param("kelvin_voigt", doc="plane contact law: 'kelvin_voigt' k d + c d' (the "
                     "force steps by c d' at touch) or 'hunt_crossley' k d^n (1 + alpha d') "
                     "(damping proportional to depth: continuous at touch)",
                     choices=("kelvin_voigt", "hunt_crossley"))
    dissipation: float = param(10.0, "nonneg", "s/m", "Hunt-Crossley dissipation alpha "
                               "(law 'hunt_crossley')")
    exponent: float = param(1.0, "positive", "", "Hunt-Crossley depth exponent n "
                            "(law 'hunt_crossley'; 1 = linear pad, 1.5 = Hertz)")
    point: tuple = param((), "any", "m", "plane point / spring anchor; () = frame at home")
    normal: tuple = param((0.0, 0.0, 1.0), "any", "", "plane normal (pointing out of the wall)")
    offset: float = param(0.05, "any", "m", "shift of the default point along -normal")
    force: tuple = param((10.0, 0.0, 0.0), "any", "N", "force of the push (kind 'force')")
    t0: float = param(0.5, "nonneg", "s", "start of the push")
    rise: float = param(0.2, "positive", "s", "ramp time of the push, up and down")
    hold: float = param(1.0, "nonneg", "s", "time the push is held at full force")


class EndEffectorContact(Environment):
    r"""Penalty contact at a frame; joint torque :math:`J^T f` (linear Jacobian, world axes).

    plane: :math:`f = \max(0, \phi(d, \dot d))\,n` with depth :math:`d = (x_0 - x)\cdot n > 0`
    (:math:`\dot d = -\dot x\cdot n`, so the damping resists penetration) and, by ``law``,
    Kelvin–Voigt :math:`\phi = k\,d + c\,\dot d` [N] (k [N/m], c [N s/m]; the force steps
    by :math:`c\,\dot d` at touch) or Hunt–Crossley (Hunt & Crossley 1975, the compliant-contact
    law of Drake and MuJoCo-style soft contact) :math:`\phi = k\,d^n(1 + \alpha\,\dot d)`
    = :math:`k\,d^n + c\,d^n\dot d` with :math:`c = k\alpha` (α [s/m], n the depth
    exponent): the damping grows with the depth, so the force is continuous at touch, and the
    max(0, ·) keeps it from pulling while the tool lifts off faster than 1/α;
    spring: :math:`f = -k(x - x_0) - c\,\dot x`;
    force: :math:`f = s(t)\,f_0`, s rising from 0 to 1 as :math:`(1 - \cos)/2` over ``rise``
    from ``t0``, held for ``hold``, falling back the same way (a person's push).
    """

    name = "contact"
    description = "end-effector contact: a plane or a spring at a frame (J^T f)"
    Params = ContactParams
    contract_params = {"offset": -0.01, "t0": 0.0, "rise": 0.01}  # plane 1 cm inside the
    # tool at home; a push from t = 0

    def __init__(self, model, params=None) -> None:
        super().__init__(model, params)
        prm = self.params
        self.frame = prm.frame or model.default_ee_frame()
        self.frame_id = model.frame_id(self.frame)
        self._data = model.model.createData()
        n = np.array(prm.normal, dtype=float)
        if n.shape != (3,) or np.linalg.norm(n) < 1e-12:
            raise ParameterError("normal", list(prm.normal), "3 values, not all zero",
                                 self.Params.owner)
        self.normal = n / np.linalg.norm(n)
        if len(prm.force) != 3:
            raise ParameterError("force", list(prm.force), "3 values", self.Params.owner)
        self.push = np.array(prm.force, dtype=float)
        if prm.point:
            if len(prm.point) != 3:
                raise ParameterError("point", list(prm.point), "() or 3 values",
                                     self.Params.owner)
            self.point = np.array(prm.point, dtype=float)
        else:
            pin.framesForwardKinematics(model.model, self._data, model.home())
            self.point = self._data.oMf[self.frame_id].translation.copy() \
                - prm.offset * self.normal

    def signal_spec(self):
        return [("f_ext", 3, True), ("contact_point", 3, True)]

    def torque(self, t, q, dq, out) -> None:
        m, d, prm = self.model.model, self._data, self.params
        J = pin.computeFrameJacobian(m, d, q, self.frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
        x = d.oMf[self.frame_id].translation
        v = J @ dq
        if prm.kind == "force":
            f = self.push_profile(t) * self.push
        elif prm.kind == "plane":
            depth = float((self.point - x) @ self.normal)
            f = self.plane_force(depth, -float(v @ self.normal)) * self.normal
        else:
            f = -prm.stiffness * (x - self.point) - prm.damping * v
        self.signals["f_ext"][:] = f
        self.signals["contact_point"][:] = x
        np.dot(J.T, f, out=out)

    def plane_force(self, depth: float, rate: float) -> float:
        """Normal force magnitude [N] of the plane at depth d [m] and rate ḋ [m/s], ≥ 0."""
        if depth <= 0.0:
            return 0.0
        p = self.params
        if p.law == "hunt_crossley":
            mag = p.stiffness * depth ** p.exponent * (1.0 + p.dissipation * rate)
        else:
            mag = p.stiffness * depth + p.damping * rate
        return max(mag, 0.0)

    def reference_torque(self, t, q, dq):
        """τ_ext = Jᵀ f with the laws of the class docstring, written out (fresh Pinocchio data)."""
        m, p = self.model.model, self.params
        data = m.createData()
        J = pin.computeFrameJacobian(m, data, q, self.frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
        pin.framesForwardKinematics(m, data, q)
        x, v = data.oMf[self.frame_id].translation, J @ dq
        if p.kind == "force":
            f = self.push_profile(t) * self.push
        elif p.kind == "spring":
            f = -p.stiffness * (x - self.point) - p.damping * v
        else:
            d, dd = (self.point - x) @ self.normal, -(v @ self.normal)
            if d <= 0.0:
                phi = 0.0
            elif p.law == "kelvin_voigt":
                phi = p.stiffness * d + p.damping * dd
            else:
                phi = p.stiffness * d ** p.exponent + p.stiffness * p.dissipation \
                    * d ** p.exponent * dd
            f = max(phi, 0.0) * self.normal
        return J.T @ f

    def push_profile(self, t: float) -> float:
        """s(t) in [0, 1] of the ``force`` kind."""
        p = self.params
        u = t - p.t0
        if u <= 0.0 or u >= 2 * p.rise + p.hold:
            return 0.0
        if u < p.rise:
            return 0.5 * (1.0 - np.cos(np.pi * u / p.rise))
        if u <= p.rise + p.hold:
            return 1.0
        return 0.5 * (1.0 + np.cos(np.pi * (u - p.rise - p.hold) / p.rise))


class TorqueParams(Params):
    """A prescribed joint torque for tests."""

    owner = "environment.torque"
    profile: str = param("constant", doc="time profile", choices=("constant", "step", "impulse"))
    torque: tuple = param((1.0,), "any", "N m", "torque per joint (1 or nv values)")
    t0: float = param(0.0, "nonneg", "s", "start time (step, impulse)")
    width: float = param(0.01, "positive", "s", "duration of the impulse")


class PrescribedTorque(Environment):
    """Constant, step or rectangular-impulse external torque (ground truth for tests)."""

    name = "torque"
    description = "prescribed constant / step / impulse joint torque (tests)"
    Params = TorqueParams

    def __init__(self, model, params=None) -> None:
        super().__init__(model, params)
        self.value = per_joint(self.params.torque, "torque", self.nv, self.Params.owner)
        p = self.params
        profile = ("constant", "step", "impulse").index(p.profile)
        self._timing = np.array([profile, p.t0, p.width], dtype=float)
        self.kernel = (ENV_PRESCRIBED, self.value, self.value, self._timing)

    def torque(self, t, q, dq, out) -> None:
        env_kernel_torque(ENV_PRESCRIBED, t, q, self.value, self.value, self._timing, out)

    def reference_torque(self, t, q, dq):
        p = self.params
        on = {"constant": True, "step": t >= p.t0,
              "impulse": p.t0 <= t < p.t0 + p.width}[p.profile]
        return self.value.copy() if on else np.zeros(self.nv)


ENVIRONMENTS: dict[str, type[Environment]] = {
    c.name: c for c in (NoContact, JointSpring, EndEffectorContact, PrescribedTorque)
}


def make_environment(name: str, model: RobotModel,
                     params: Mapping[str, Any] | None = None) -> Environment:
    """Build a registered environment; unknown names list the registered ones."""
    return lookup(ENVIRONMENTS, name, "environment")(model, params)


# The "function" block wraps a user function; it lives in user_functions, which needs this
# module complete, and registers itself here on import (so every reader of the registry sees it).
from . import user_functions  # noqa: E402, F401
