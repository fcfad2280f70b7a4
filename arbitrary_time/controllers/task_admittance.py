r"""Task-space admittance: the tool yields to the estimated wrench, mapped to joint references.

Sign convention: :math:`\hat F` is the wrench the environment (a surface, a person) applies *on
the tool*, world axes (see :mod:`arbitrary_time.wrench`); the tool moves along it.

(T1) admittance, in the error :math:`z = x_r - x_d` (position) and, with ``orientation``, the
rotation vector :math:`\theta` of :math:`R_r = \exp(\theta) R_d`:

.. math:: M_d(\ddot x_r - \ddot x_d) + D_d(\dot x_r - \dot x_d) + K_d(x_r - x_d) = \hat F

(for a set-point, :math:`M_d\ddot x_r + D_d\dot x_r + K_d(x_r - x_d) = \hat F`; at rest under a
constant force the tool sits :math:`\hat F / K_d` from x_d). The rotational part uses
:math:`\omega_r \approx \dot\theta` (small compliant rotations) and :math:`R_d` = the frame's
orientation at the start posture.

(T2) joint references by damped least-squares resolved acceleration at the reference itself
:math:`(q_r, \dot q_r)`, with a posture task in the null space:

.. math::
    e = x_r - x(q_r), \quad \dot e = \dot x_r - J\dot q_r, \quad
    \ddot q_r = J^\# (\ddot x_r + K_v\dot e + K_p e - \dot J\dot q_r)
              + (I - J^\# J)\big(k_p (q_{post} \ominus q_r) - k_v \dot q_r\big)

:math:`J^\#` the damped inverse of :mod:`arbitrary_time.wrench`, :math:`\dot J\dot q_r` the
frame's classical acceleration at zero joint acceleration (Pinocchio). Then
:math:`q_r \leftarrow q_r \oplus h\dot q_r`, :math:`\dot q_r \leftarrow \dot q_r + h\ddot q_r`
(explicit Euler, like Eq. 2's model), so the three references handed to the controller are
consistent by construction, and the task error obeys
:math:`\ddot e + K_v \dot e + K_p e = 0` away from singularities.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..block import ParamsInput, PeriodicBlock
from ..exceptions import ParameterError
from ..lazy_import import pin
from ..model import RobotModel
from ..parameters import Params, param
from ..signals import Signals
from ..wrench import dls_inverse, dls_inverse_into


@njit(cache=True)
def task_acceleration(J, Jp, dq, v_r, a_r, e, jdq, posture, kp, kv, out) -> None:
    r"""(T2): :math:`\ddot q_r = J^\# (a_r + K_v(v_r - J\dot q) + K_p e - \dot J\dot q)
    + (I - J^\# J)\,posture` into ``out`` (J^# given).
    """
    task = a_r + kv * (v_r - J @ dq) + kp * e - jdq
    out[:] = Jp @ task + posture - Jp @ (J @ posture)


class TaskAdmittanceParams(Params):
    """Desired Cartesian inertia, damping, stiffness (diagonal, world axes) and the kinematic
    gains that map x_r to joint references.
    """

    owner = "admittance.task"
    orientation: bool = param(False, doc="also make the orientation compliant (6-D wrench)")
    Md: tuple = param((2.0,), "positive", "kg", "desired inertia (1 or 3 values)")
    Dd: tuple = param((120.0,), "nonneg", "N s/m", "desired damping (1 or 3 values)")
    Kd: tuple = param((1000.0,), "nonneg", "N/m", "desired stiffness (1 or 3 values)")
    Md_rot: tuple = param((0.05,), "positive", "kg m^2", "rotational inertia (orientation)")
    Dd_rot: tuple = param((2.0,), "nonneg", "N m s/rad", "rotational damping (orientation)")
    Kd_rot: tuple = param((20.0,), "nonneg", "N m/rad", "rotational stiffness (orientation)")
    kp_task: float = param(2500.0, "positive", "1/s^2", "K_p of the task error e = x_r - x(q_r)")
    kv_task: float = param(100.0, "positive", "1/s", "K_v of the task error")
    kp_posture: float = param(25.0, "nonneg", "1/s^2", "null-space posture stiffness")
    kv_posture: float = param(10.0, "nonneg", "1/s", "null-space posture damping")
    dls_epsilon: float = param(0.05, "positive", "m/rad", "sigma_min below which J is damped")
    dls_lambda: float = param(0.05, "positive", "m/rad", "damping at a singularity")


def _three(values: tuple, name: str) -> np.ndarray:
    if len(values) == 1:
        return np.full(3, float(values[0]))
    if len(values) != 3:
        raise ParameterError(name, list(values), "1 or 3 values", TaskAdmittanceParams.owner)
    return np.array(values, dtype=float)


class TaskSpaceAdmittance(PeriodicBlock):
    """(T1)-(T2) driven by the in-loop wrench estimate; ``enabled=False`` sets F̂ = 0.

    Attributes:
        signals: recorded x_r, dx_r, x_d (3) [m, m/s], e_task (3) [m] = x_r − x(q_r), q_r (nq),
            dq_r (nv); internal z, dz (m), ddq_r (nv) and the integrated state.
        rows: 3 (position) or 6 (position and orientation).
        task_space: True (the simulator feeds it Cartesian references).
    """

    name = "task"
    description = "task-space admittance on the estimated wrench (DLS, null-space posture)"
    Params = TaskAdmittanceParams
    task_space = True

    def __init__(self, model: RobotModel, control_period: float,
                 params: ParamsInput = None, enabled: bool = True, frame: str = "") -> None:
        super().__init__(model, control_period, params)
        prm: TaskAdmittanceParams = self.params
        self.enabled = enabled
        self.frame = frame or model.default_ee_frame()
        self.frame_id = model.frame_id(self.frame)
        self.rows = 6 if prm.orientation else 3
        m, nq, nv = self.rows, model.nq, model.nv
        diag = [_three(prm.Md, "Md"), _three(prm.Dd, "Dd"), _three(prm.Kd, "Kd")]
        if prm.orientation:
            for k, name in enumerate(("Md_rot", "Dd_rot", "Kd_rot")):
                diag[k] = np.concatenate([diag[k], _three(getattr(prm, name), name)])
        self.Md, self.Dd, self.Kd = diag
        self.signals = Signals([
            ("x_r", 3, True), ("dx_r", 3, True), ("x_d", 3, True), ("e_task", 3, True),
            ("q_r", nq, True), ("dq_r", nv, True), ("ddq_r", nv, False),
            ("z", m, False), ("dz", m, False), ("q_state", nq, False), ("dq_state", nv, False),
            ("R_d", 9, False)])
        s = self.signals
        self.q_r, self.dq_r, self.ddq_r = s["q_r"], s["dq_r"], s["ddq_r"]
        self._data = model.model.createData()
        self._zero_a = np.zeros(nv)
        self._pinv = np.zeros((nv, m))
        self._fresh = True
        self.reset()

    def __repr__(self) -> str:
        return (f"{type(self).__name__}({self.params!r}, h={self.h}, enabled={self.enabled}, "
                f"frame={self.frame!r})")

    def reset(self) -> None:
        """Start over: the first step sets q_r = posture, x_r = x(posture), ẋ_r = 0."""
        self.signals.data[:] = 0.0
        self._fresh = True

    def kinematics(self, q: np.ndarray, dq: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        r"""Frame position (3), rotation (3×3), Jacobian (rows × nv) and :math:`\dot J\dot q`
        (rows) at (q, q̇), world axes.
        """
        m, d, fid = self.model.model, self._data, self.frame_id
        pin.forwardKinematics(m, d, q, dq, self._zero_a)
        acc = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
        J = pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL_WORLD_ALIGNED)[:self.rows]
        oMf = pin.updateFramePlacement(m, d, fid)
        jdq = acc.linear if self.rows == 3 else np.concatenate([acc.linear, acc.angular])
        return oMf.translation.copy(), oMf.rotation.copy(), J, jdq

    def step_task(self, q_posture: np.ndarray, x_d: np.ndarray, dx_d: np.ndarray,
                  ddx_d: np.ndarray, f_hat: np.ndarray) -> None:
        """One period: write q_r, q̇_r, q̈_r for this step, then advance the state.

        Args:
            q_posture: the null-space posture (nq,) (the task reference's, constant).
            x_d: desired frame position (3,) [m].
            dx_d: its velocity (3,) [m/s].
            ddx_d: its acceleration (3,) [m/s²].
            f_hat: the estimated wrench on the tool (rows,) [N (, N m)].
        """
        self._advance(q_posture, x_d, dx_d, ddx_d, f_hat, compiled=True)

    def reference_step(self, q_posture: np.ndarray, x_d: np.ndarray, dx_d: np.ndarray,
                       ddx_d: np.ndarray, f_hat: np.ndarray) -> None:
        """:meth:`step_task` with (T2) written literally in numpy (the kernels' twin).

        Args:
            q_posture: the null-space posture (nq,).
            x_d: desired frame position (3,) [m].
            dx_d: its velocity (3,) [m/s].
            ddx_d: its acceleration (3,) [m/s²].
            f_hat: the estimated wrench on the tool (rows,).
        """
        self._advance(q_posture, x_d, dx_d, ddx_d, f_hat, compiled=False)

    def _advance(self, q_posture, x_d, dx_d, ddx_d, f_hat, compiled: bool) -> None:
        s, prm, h, rows = self.signals, self.params, self.h, self.rows
        model = self.model
        z, dz, qs, dqs = s["z"], s["dz"], s["q_state"], s["dq_state"]
        if self._fresh:
            qs[:] = q_posture
            x0, R0, _, _ = self.kinematics(qs, dqs)
            s["R_d"][:] = R0.ravel()
            z[:3] = x0 - x_d
            dz[:3] = -dx_d
            self._fresh = False
        force = f_hat if self.enabled else 0.0
        ddz = (force - self.Dd * dz - self.Kd * z) / self.Md  # (T1)
        x_r, dx_r = x_d + z[:3], dx_d + dz[:3]
        ddx_r = ddx_d + ddz[:3]
        p, R, J, jdq = self.kinematics(qs, dqs)  # (T2) at the reference (q_r, q̇_r)
        e = x_r - p
        if rows == 6:
            R_r = pin.exp3(z[3:]) @ s["R_d"].reshape(3, 3)
            e = np.concatenate([e, pin.log3(R_r @ R.T)])
            v_r = np.concatenate([dx_r, dz[3:]])
            a_r = np.concatenate([ddx_r, ddz[3:]])
        else:
            v_r, a_r = dx_r, ddx_r
        posture = prm.kp_posture * model.difference(q_posture, qs) - prm.kv_posture * dqs
        self.q_r[:], self.dq_r[:] = qs, dqs
        if compiled:
            J = np.ascontiguousarray(J)
            dls_inverse_into(J, prm.dls_epsilon, prm.dls_lambda, self._pinv)
            task_acceleration(J, self._pinv, dqs, v_r, a_r, e, jdq, posture, prm.kp_task,
                              prm.kv_task, self.ddq_r)
        else:
            Jp = dls_inverse(J, prm.dls_epsilon, prm.dls_lambda)
            self.ddq_r[:] = Jp @ (a_r + prm.kv_task * (v_r - J @ dqs) + prm.kp_task * e - jdq) \
                + (np.eye(self.nv) - Jp @ J) @ posture
        ddq = self.ddq_r
        s["x_r"][:], s["dx_r"][:], s["x_d"][:], s["e_task"][:] = x_r, dx_r, x_d, e[:3]
        z += h * dz
        dz += h * ddz
        qs[:] = model.integrate(qs, dqs, h)
        dqs += h * ddq
