r"""Baseline tracking laws with the same interface as Eq. (15).

* Predefined-time SMC of [13] (paper-notes §10): :math:`s = e_2 + \lambda e_1`,
  :math:`a = \ddot q_r - \lambda e_2 - \Phi_{pt}(s)`.
* Computed-torque PD: :math:`a = \ddot q_r - k_v e_2 - k_p e_1`.

Both apply :math:`\tau = C\dot q + G - \hat\tau_{ext} + M a`.
"""

from __future__ import annotations

from numba import njit

from ..functions import predefined_phi_into, predefined_phi_reference
from ..layout import view
from ..parameters import Params, param
from .base import (
    ACC,
    BASE_LAYOUT,
    E1,
    E2,
    TAU,
    Controller,
    inverse_dynamics_law,
    reference_errors,
    reference_torque,
    tracking_errors,
)

PT_LAYOUT = BASE_LAYOUT + ("s_ec", "phi_pt_s_ec")
S_EC, PHI_PT_S_EC = range(len(BASE_LAYOUT), 6)
PT_CONSTANTS = ("lam", "T_c", "eta")
LAM, T_C, ETA = range(3)
PD_CONSTANTS = ("kp", "kv")
KP, KV = range(2)


@njit(cache=True)
def _pt_step(q, dq, q_r, dq_r, ddq_r, tau_ext_hat, M, C, G, data, b, c, e1_given) -> None:
    tau, e1, e2, acc = view(data, b, TAU), view(data, b, E1), view(data, b, E2), \
        view(data, b, ACC)
    s_ec, phi_pt = view(data, b, S_EC), view(data, b, PHI_PT_S_EC)
    lam = c[LAM]
    tracking_errors(q, dq, q_r, dq_r, e1, e2, e1_given)
    for i in range(e1.shape[0]):
        s_ec[i] = e2[i] + lam * e1[i]
    predefined_phi_into(s_ec, c[T_C], c[ETA], phi_pt)
    for i in range(e1.shape[0]):
        acc[i] = ddq_r[i] - lam * e2[i] - phi_pt[i]
    inverse_dynamics_law(M, C, G, dq, acc, tau_ext_hat, tau)


@njit(cache=True)
def _pd_step(q, dq, q_r, dq_r, ddq_r, tau_ext_hat, M, C, G, data, b, c, e1_given) -> None:
    tau, e1, e2, acc = view(data, b, TAU), view(data, b, E1), view(data, b, E2), \
        view(data, b, ACC)
    tracking_errors(q, dq, q_r, dq_r, e1, e2, e1_given)
    for i in range(e1.shape[0]):
        acc[i] = ddq_r[i] - c[KV] * e2[i] - c[KP] * e1[i]
    inverse_dynamics_law(M, C, G, dq, acc, tau_ext_hat, tau)


class PredefinedTimeSMCParams(Params):
    """Parameters of the [13] comparison controller (paper-notes §10, §11)."""

    owner = "controller.predefined_time"
    lam: float = param(5.0, "positive", "1/s", "slope lambda of the linear surface")
    eta: float = param(1 / 3, "open01", "", "exponent eta of the predefined-time function")
    T_c: float = param(1.5, "positive", "s", "predefined setting time of the surface")


class PredefinedTimeSMC(Controller):
    """Predefined-time SMC of [13] with a linear sliding surface (Fig. 5 comparison).

    Its surface s_ec = e2 + λ e1 is recorded under the same name as Eq. (15)'s, as Fig. 5(c)
    compares them.
    """

    name = "predefined_time"
    description = "predefined-time SMC of [13] with linear surface (Fig. 5 baseline)"
    Params = PredefinedTimeSMCParams
    LAYOUT = PT_LAYOUT
    CONSTANTS = PT_CONSTANTS
    kernel = staticmethod(_pt_step)

    @classmethod
    def designed_bounds(cls, params, result):
        """The linear surface s_ec within T_c (paper-notes §10); e1 then decays at rate λ."""
        return {"s_ec": (float(params["T_c"]), "T_c")}

    def signal_spec(self):
        return [("s_ec", self.nv, True, "scratch"), ("phi_pt_s_ec", self.nv, False, "scratch")]

    def reference_step(self, q, dq, q_r, dq_r, ddq_r, tau_ext_hat, M, C, G) -> None:
        """s_ec = e2 + λ e1, τ = C q̇ + G − v_F + M (q̈_r − λ e2 − Φ_pt(s_ec)) (paper-notes §10)."""
        s, prm = self.signals, self.params
        e1, e2 = reference_errors(self.model, q, dq, q_r, dq_r)
        s_ec = e2 + prm.lam * e1
        phi_pt = predefined_phi_reference(s_ec, prm.T_c, prm.eta)
        acc = ddq_r - prm.lam * e2 - phi_pt
        tau = reference_torque(M, C, G, dq, acc, tau_ext_hat)
        for name, value in (("e1", e1), ("e2", e2), ("s_ec", s_ec), ("phi_pt_s_ec", phi_pt),
                            ("acc", acc), ("tau", tau)):
            s[name][:] = value


class ComputedTorquePDParams(Params):
    """Gains of computed-torque PD (defaults: 10 rad/s, critically damped)."""

    owner = "controller.computed_torque"
    kp: float = param(100.0, "nonneg", "1/s^2", "position gain")
    kv: float = param(20.0, "nonneg", "1/s", "velocity gain (kv, not the admittance Kd)")


class ComputedTorquePD(Controller):
    """Computed-torque PD with the force estimate compensated."""

    name = "computed_torque"
    description = "computed-torque PD (exponential convergence)"
    Params = ComputedTorquePDParams
    CONSTANTS = PD_CONSTANTS
    kernel = staticmethod(_pd_step)

    def reference_step(self, q, dq, q_r, dq_r, ddq_r, tau_ext_hat, M, C, G) -> None:
        """τ = C q̇ + G − τ̂ext + M (q̈_r − kv e2 − kp e1)."""
        s, prm = self.signals, self.params
        e1, e2 = reference_errors(self.model, q, dq, q_r, dq_r)
        acc = ddq_r - prm.kv * e2 - prm.kp * e1
        for name, value in (("e1", e1), ("e2", e2), ("acc", acc),
                            ("tau", reference_torque(M, C, G, dq, acc, tau_ext_hat))):
            s[name][:] = value
