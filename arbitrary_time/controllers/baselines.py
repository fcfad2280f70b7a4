r"""Baseline tracking laws with the same interface as Eq. (15).

* Predefined-time SMC of [13] (paper-notes §10): :math:`s = e_2 + \lambda e_1`,
  :math:`a = \ddot q_r - \lambda e_2 - \Phi_{pt}(s)`.
* Computed-torque PD: :math:`a = \ddot q_r - K_d e_2 - K_p e_1`.

Both apply :math:`\tau = C\dot q + G - \hat\tau_{ext} + M a`.
"""

from __future__ import annotations

from numba import njit

from ..functions import predefined_phi_into
from ..parameters import Params, param
from .base import Controller, inverse_dynamics_law, tracking_errors


@njit(cache=True)
def _pt_step(q, dq, q_r, dq_r, ddq_r, tau_hat, M, C, G, data, b, c, e1_given) -> None:
    tau, e1, e2, acc, s, tmp = (data[b[0, 0]:b[0, 1]], data[b[1, 0]:b[1, 1]],
                                data[b[2, 0]:b[2, 1]], data[b[3, 0]:b[3, 1]],
                                data[b[4, 0]:b[4, 1]], data[b[5, 0]:b[5, 1]])
    lam, T, eta = c[0], c[1], c[2]
    tracking_errors(q, dq, q_r, dq_r, e1, e2, e1_given)
    for i in range(e1.shape[0]):
        s[i] = e2[i] + lam * e1[i]
    predefined_phi_into(s, T, eta, tmp)
    for i in range(e1.shape[0]):
        acc[i] = ddq_r[i] - lam * e2[i] - tmp[i]
    inverse_dynamics_law(M, C, G, dq, acc, tau_hat, tau)


@njit(cache=True)
def _pd_step(q, dq, q_r, dq_r, ddq_r, tau_hat, M, C, G, data, b, c, e1_given) -> None:
    tau, e1, e2, acc = (data[b[0, 0]:b[0, 1]], data[b[1, 0]:b[1, 1]], data[b[2, 0]:b[2, 1]],
                        data[b[3, 0]:b[3, 1]])
    kp, kd = c[0], c[1]
    tracking_errors(q, dq, q_r, dq_r, e1, e2, e1_given)
    for i in range(e1.shape[0]):
        acc[i] = ddq_r[i] - kd * e2[i] - kp * e1[i]
    inverse_dynamics_law(M, C, G, dq, acc, tau_hat, tau)


class PredefinedTimeSMCParams(Params):
    """Parameters of the [13] comparison controller (paper-notes §10, §11)."""

    owner = "controller.predefined_time"
    lam: float = param(5.0, "positive", "1/s", "slope lambda of the linear surface")
    eta: float = param(1 / 3, "open01", "", "exponent eta of the predefined-time function")
    T_c: float = param(1.5, "positive", "s", "predefined setting time of the surface")


class PredefinedTimeSMC(Controller):
    """Predefined-time SMC of [13] with a linear sliding surface (Fig. 5 comparison)."""

    name = "predefined_time"
    description = "predefined-time SMC of [13] with linear surface (Fig. 5 baseline)"
    Params = PredefinedTimeSMCParams

    def __init__(self, model, control_period, params=None) -> None:
        super().__init__(model, control_period, params)
        p = self.params
        self._compile(_pt_step, ("s_ec", "tmp"), [p.lam, p.T_c, p.eta])

    def signal_spec(self):
        return [("s_ec", self.nv, True), ("tmp", self.nv, False)]


class ComputedTorquePDParams(Params):
    """Gains of computed-torque PD (defaults: 10 rad/s, critically damped)."""

    owner = "controller.computed_torque"
    kp: float = param(100.0, "nonneg", "1/s^2", "position gain")
    kd: float = param(20.0, "nonneg", "1/s", "velocity gain")


class ComputedTorquePD(Controller):
    """Computed-torque PD with the force estimate compensated."""

    name = "computed_torque"
    description = "computed-torque PD (exponential convergence)"
    Params = ComputedTorquePDParams

    def __init__(self, model, control_period, params=None) -> None:
        super().__init__(model, control_period, params)
        self._compile(_pd_step, (), [self.params.kp, self.params.kd])
