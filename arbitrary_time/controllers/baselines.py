r"""Baseline tracking laws with the same interface as Eq. (15).

* Predefined-time SMC of [13] (SPEC §10): :math:`s = e_2 + \lambda e_1`,
  :math:`a = \ddot q_r - \lambda e_2 - \Phi_{pt}(s)`.
* Computed-torque PD: :math:`a = \ddot q_r - K_d e_2 - K_p e_1`.

Both apply :math:`\tau = C\dot q + G - \hat\tau_{ext} + M a`.
"""

from __future__ import annotations

from numba import njit

from ..functions import predefined_phi_into
from ..parameters import Params, param
from .base import Controller


@njit(cache=True)
def _pt_acceleration(e1, e2, ddq_r, s, tmp, acc, lam, T, eta) -> None:
    for i in range(e1.shape[0]):
        s[i] = e2[i] + lam * e1[i]
    predefined_phi_into(s, T, eta, tmp)
    for i in range(e1.shape[0]):
        acc[i] = ddq_r[i] - lam * e2[i] - tmp[i]


@njit(cache=True)
def _pd_acceleration(e1, e2, ddq_r, acc, kp, kd) -> None:
    for i in range(e1.shape[0]):
        acc[i] = ddq_r[i] - kd * e2[i] - kp * e1[i]


class PredefinedTimeSMCParams(Params):
    """Parameters of the [13] comparison controller (SPEC §10/§11)."""

    owner = "controller.predefined_time"
    lam: float = param(5.0, "positive", "1/s", "slope lambda of the linear surface")
    eta: float = param(1 / 3, "open01", "", "exponent eta of the predefined-time function")
    T_c: float = param(1.5, "positive", "s", "predefined setting time of the surface")


class PredefinedTimeSMC(Controller):
    """Predefined-time SMC of [13] with a linear sliding surface (Fig. 5 comparison)."""

    name = "predefined_time"
    description = "predefined-time SMC of [13] with linear surface (Fig. 5 baseline)"
    Params = PredefinedTimeSMCParams

    def signal_spec(self):
        return [("s_ec", self.nv, True), ("tmp", self.nv, False)]

    def _acceleration(self, ddq_r) -> None:
        p = self.params
        _pt_acceleration(self._e1, self._e2, ddq_r, self.signals["s_ec"], self.signals["tmp"],
                         self._acc, p.lam, p.T_c, p.eta)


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

    def _acceleration(self, ddq_r) -> None:
        _pd_acceleration(self._e1, self._e2, ddq_r, self._acc, self.params.kp, self.params.kd)
