r"""The paper's arbitrary-time sliding-mode tracking controller (Eq. 15, paper-notes §9).

.. math::
    s_{ec} = e_2 + \Phi_{e1}(e_1), \quad
    \tau = C\dot q + G - \hat\tau_{ext} + M\Big(\ddot q_r - \frac{d\Phi_{e1}}{dt}
           - \Phi_{e2}(s_{ec})\Big)

with :math:`e_1 = q - q_r`, :math:`e_2 = \dot q - \dot q_r`, the per-joint
singularity-avoiding :math:`\Phi_{e1}` and :math:`d\Phi_{e1}/dt = \Phi_{e1}'(e_1)\,e_2`.
"""

from __future__ import annotations

from numba import njit

from ..functions import phi_e1_into, phi_into, singularity_coefficients
from ..parameters import Params, param
from .base import Controller, inverse_dynamics_law, tracking_errors


@njit(cache=True)
def _at_step(q, dq, q_r, dq_r, ddq_r, tau_hat, M, C, G, data, b, c, e1_given) -> None:
    tau, e1, e2, acc, s_ec, pe1, slope, tmp, band, k1, k2 = (
        data[b[0, 0]:b[0, 1]], data[b[1, 0]:b[1, 1]], data[b[2, 0]:b[2, 1]],
        data[b[3, 0]:b[3, 1]], data[b[4, 0]:b[4, 1]], data[b[5, 0]:b[5, 1]],
        data[b[6, 0]:b[6, 1]], data[b[7, 0]:b[7, 1]], data[b[8, 0]:b[8, 1]],
        data[b[9, 0]:b[9, 1]], data[b[10, 0]:b[10, 1]])
    T1, rho1, T2, rho2 = c[0], c[1], c[2], c[3]
    tracking_errors(q, dq, q_r, dq_r, e1, e2, e1_given)
    phi_e1_into(e1, T1, rho1, band, k1, k2, pe1, slope)
    for i in range(e1.shape[0]):
        s_ec[i] = e2[i] + pe1[i]
    phi_into(s_ec, T2, rho2, tmp)
    for i in range(e1.shape[0]):
        acc[i] = ddq_r[i] - slope[i] * e2[i] - tmp[i]
    inverse_dynamics_law(M, C, G, dq, acc, tau_hat, tau)


class ArbitraryTimeSMCParams(Params):
    """Parameters of Eq. (15); defaults are the paper's (paper-notes §11)."""

    owner = "controller.arbitrary_time"
    T_ec1: float = param(1.5, "positive", "s", "setting time of e1 on the surface (Phi_e1)")
    T_ec2: float = param(1.5, "positive", "s", "setting time of s_ec (Phi_e2)")
    rho_ec1: float = param(1 / 3, "open01", "", "exponent of Phi_e1")
    rho_ec2: float = param(1 / 3, "open01", "", "exponent of Phi_e2")
    band: float = param(1e-3, "positive", "rad", "singularity band phi_i of Phi_e1")
    variant: str = param("paper", doc="polynomial-branch coefficients", choices=("paper", "c1"))


class ArbitraryTimeSMC(Controller):
    """Yang-Hua-Li arbitrary-time sliding-mode controller with singularity avoidance."""

    name = "arbitrary_time"
    description = "the paper's arbitrary-time sliding-mode controller (Eq. 15)"
    Params = ArbitraryTimeSMCParams

    def __init__(self, model, control_period, params=None) -> None:
        super().__init__(model, control_period, params)
        prm: ArbitraryTimeSMCParams = self.params
        self._compile(_at_step, ("s_ec", "phi_e1", "slope", "tmp", "band", "k1", "k2"),
                      [prm.T_ec1, prm.rho_ec1, prm.T_ec2, prm.rho_ec2])
        self.reset()

    def reset(self) -> None:
        super().reset()
        prm = self.params
        k1, k2 = singularity_coefficients(prm.T_ec1, prm.rho_ec1, prm.band, prm.variant)
        self.signals["band"][:] = prm.band
        self.signals["k1"][:] = k1
        self.signals["k2"][:] = k2

    def signal_spec(self):
        n = self.nv
        return [("s_ec", n, True), ("phi_e1", n, False), ("slope", n, False), ("tmp", n, False),
                ("band", n, False), ("k1", n, False), ("k2", n, False)]
