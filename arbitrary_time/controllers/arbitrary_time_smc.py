r"""The paper's arbitrary-time sliding-mode tracking controller (Eq. 15, paper-notes §9).

.. math::
    s_{ec} = e_2 + \Phi_{e1}(e_1), \quad
    \tau = C\dot q + G - \hat\tau_{ext} + M\Big(\ddot q_r - \frac{d\Phi_{e1}}{dt}
           - \Phi_{e2}(s_{ec})\Big)

with :math:`e_1 = q - q_r`, :math:`e_2 = \dot q - \dot q_r`, the per-joint
singularity-avoiding :math:`\Phi_{e1}` and :math:`d\Phi_{e1}/dt = \Phi_{e1}'(e_1)\,e_2`.

Extension for sampled loops (off by default, paper-notes §17): ``phi_step = "exact"`` puts
:math:`(s_{ec} - s_{ec}^+)/h` in place of :math:`\Phi_{e2}(s_{ec})`, where :math:`s_{ec}^+` is
the exact flow of :math:`\dot s = -\Phi_{e2}(s)` one period later: the torque held over the
period drives the surface to where the continuous law would have put it. With
``zoh_lead`` λ > 0 the law compensates :math:`\hat\tau_{ext} + (\lambda/h)(\hat\tau_{ext,k}
- \hat\tau_{ext,k-1})` instead of :math:`\hat\tau_{ext}`: the external torque predicted λ
seconds ahead, the mean of what acts over the held period (λ = h/2 for an estimate of
τext(t_k), h for one of τext(t_k − h/2)).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..functions import (
    exact_phi_flow,
    phi_e1_into,
    phi_e1_reference,
    phi_flow_rate_into,
    phi_into,
    phi_reference,
    settling_time_bound,
    singularity_coefficients,
)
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

LAYOUT = BASE_LAYOUT + ("s_ec", "phi_e1", "phi_e1_slope", "phi_e2_s_ec", "band", "k1", "k2",
                        "tau_ext_prev", "tau_ext_pred")
S_EC, PHI_E1, PHI_E1_SLOPE, PHI_E2_S_EC, BAND, K1, K2, TAU_EXT_PREV, TAU_EXT_PRED = \
    range(len(BASE_LAYOUT), 13)
CONSTANTS = ("T_ec1", "rho_ec1", "T_ec2", "rho_ec2", "h", "exact_flow", "zoh_lead")
T_EC1, RHO_EC1, T_EC2, RHO_EC2, H, EXACT_FLOW, ZOH_LEAD = range(7)


@njit(cache=True)
def _at_step(q, dq, q_r, dq_r, ddq_r, tau_ext_hat, M, C, G, data, b, c, e1_given) -> None:
    tau, e1, e2, acc = view(data, b, TAU), view(data, b, E1), view(data, b, E2), \
        view(data, b, ACC)
    s_ec, phi_e1, slope, phi_e2_s_ec = view(data, b, S_EC), view(data, b, PHI_E1), \
        view(data, b, PHI_E1_SLOPE), view(data, b, PHI_E2_S_EC)
    tracking_errors(q, dq, q_r, dq_r, e1, e2, e1_given)
    phi_e1_into(e1, c[T_EC1], c[RHO_EC1], view(data, b, BAND), view(data, b, K1),
                view(data, b, K2), phi_e1, slope)
    for i in range(e1.shape[0]):
        s_ec[i] = e2[i] + phi_e1[i]
    if c[EXACT_FLOW] != 0.0:
        phi_flow_rate_into(s_ec, c[H], c[T_EC2], c[RHO_EC2], 0.0, phi_e2_s_ec)
    else:
        phi_into(s_ec, c[T_EC2], c[RHO_EC2], phi_e2_s_ec)
    for i in range(e1.shape[0]):
        acc[i] = ddq_r[i] - slope[i] * e2[i] - phi_e2_s_ec[i]
    if c[ZOH_LEAD] > 0.0:  # extension: the estimate predicted over the held period
        prev, pred = view(data, b, TAU_EXT_PREV), view(data, b, TAU_EXT_PRED)
        gain = c[ZOH_LEAD] / c[H]
        for i in range(e1.shape[0]):
            pred[i] = tau_ext_hat[i] + gain * (tau_ext_hat[i] - prev[i])
            prev[i] = tau_ext_hat[i]
        inverse_dynamics_law(M, C, G, dq, acc, pred, tau)
    else:
        inverse_dynamics_law(M, C, G, dq, acc, tau_ext_hat, tau)


class ArbitraryTimeSMCParams(Params):
    """Parameters of Eq. (15); defaults are the paper's (paper-notes §11)."""

    owner = "controller.arbitrary_time"
    T_ec1: float = param(1.5, "positive", "s", "setting time of e1 on the surface (Phi_e1)")
    T_ec2: float = param(1.5, "positive", "s", "setting time of s_ec (Phi_e2)")
    rho_ec1: float = param(1 / 3, "open01", "", "exponent of Phi_e1")
    rho_ec2: float = param(1 / 3, "open01", "", "exponent of Phi_e2")
    band: float = param(1e-3, "positive", "rad", "singularity band phi_i of Phi_e1")
    variant: str = param("paper", doc="polynomial-branch coefficients", choices=("paper", "c1"))
    phi_step: str = param("euler", doc="EXTENSION beyond the paper: 'exact' drives s_ec to "
                                       "the exact flow of Phi_e2 one period later instead of "
                                       "the continuous-time Phi_e2(s_ec)",
                          choices=("euler", "exact"))
    zoh_lead: float = param(0.0, "nonneg", "s", "EXTENSION beyond the paper: compensate the "
                                                "estimate extrapolated this far ahead (h/2: "
                                                "the mean over the zero-order hold)")


class ArbitraryTimeSMC(Controller):
    """Yang-Hua-Li arbitrary-time sliding-mode controller with singularity avoidance."""

    name = "arbitrary_time"
    description = "the paper's arbitrary-time sliding-mode controller (Eq. 15)"
    Params = ArbitraryTimeSMCParams
    LAYOUT = LAYOUT
    CONSTANTS = CONSTANTS
    kernel = staticmethod(_at_step)

    @classmethod
    def designed_bounds(cls, params, result):
        """s_ec by Lemma 1 from ‖s_ec(0)‖, e1 within T_ec1 + T_ec2 (paper-notes §9)."""
        if "s_ec" not in result or not len(result["s_ec"]):
            return {}
        s0 = float(np.linalg.norm(result["s_ec"][0]))
        return {"s_ec": (settling_time_bound(s0, float(params["T_ec2"]),
                                             float(params["rho_ec2"])),
                         "Lemma 1: T_ec2 (1 − exp(−‖s_ec(0)‖^ρ_ec2))"),
                "e1": (float(params["T_ec1"]) + float(params["T_ec2"]), "T_ec1 + T_ec2")}

    def __init__(self, model, control_period, params=None) -> None:
        super().__init__(model, control_period, params)
        prm = self.params
        k1, k2 = singularity_coefficients(prm.T_ec1, prm.rho_ec1, prm.band, prm.variant)
        self.signals["band"][:] = prm.band
        self.signals["k1"][:] = k1
        self.signals["k2"][:] = k2

    def derived_constants(self):
        return {"h": self.h, "exact_flow": float(self.params.phi_step == "exact"),
                "zoh_lead": self.params.zoh_lead}

    def signal_spec(self):
        n = self.nv
        return [("s_ec", n, True, "scratch"), ("phi_e1", n, False, "scratch"),
                ("phi_e1_slope", n, False, "scratch"), ("phi_e2_s_ec", n, False, "scratch"),
                ("band", n, False, "constant"), ("k1", n, False, "constant"),
                ("k2", n, False, "constant"), ("tau_ext_prev", n, False),
                ("tau_ext_pred", n, False, "scratch")]

    def reference_step(self, q, dq, q_r, dq_r, ddq_r, tau_ext_hat, M, C, G) -> None:
        """Eq. (15) in numpy (paper-notes §9)."""
        s, prm = self.signals, self.params
        e1, e2 = reference_errors(self.model, q, dq, q_r, dq_r)   # e1 = q - q_r, e2 = q' - q_r'
        phi_e1, slope = phi_e1_reference(e1, prm.T_ec1, prm.rho_ec1, s["band"], s["k1"],
                                         s["k2"])
        s_ec = e2 + phi_e1                                         # s_ec = e2 + Phi_e1(e1)
        phi_e2 = phi_reference(s_ec, prm.T_ec2, prm.rho_ec2) if prm.phi_step == "euler" else \
            (s_ec - exact_phi_flow(s_ec, self.h, prm.T_ec2, prm.rho_ec2)) / self.h  # §17
        # (15) tau = C q' + G - v_F + M (q_r'' - dPhi_e1/dt - Phi_e2(s_ec)),
        #      dPhi_e1/dt = Phi_e1'(e1) e2 per joint
        acc = ddq_r - slope * e2 - phi_e2
        if prm.zoh_lead > 0:  # extension: tau_ext_hat extrapolated zoh_lead ahead (§17)
            pred = tau_ext_hat + prm.zoh_lead / self.h * (tau_ext_hat - s["tau_ext_prev"])
            s["tau_ext_prev"][:] = tau_ext_hat
            s["tau_ext_pred"][:] = pred
            tau_ext_hat = pred
        tau = reference_torque(M, C, G, dq, acc, tau_ext_hat)
        for name, value in (("e1", e1), ("e2", e2), ("s_ec", s_ec), ("phi_e1", phi_e1),
                            ("phi_e1_slope", slope), ("phi_e2_s_ec", phi_e2), ("acc", acc),
                            ("tau", tau)):
            s[name][:] = value
