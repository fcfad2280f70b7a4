r"""The paper's arbitrary-time force observer with its two-layer adaptive gain (Eqs. 7-14).

.. math::
    e_{vir} = \xi - p, \quad
    \dot\xi = C^T\dot q - G + \tau - \Phi_1(e_{vir}) + v_F, \quad
    s_o = v_F - \tau_{raw}, \quad
    \dot v_F = -\alpha_o\,\mathrm{sign}(s_o) - \Phi_2(s_o), \quad \hat\tau_{ext} = v_F

with :math:`\alpha_o` adapted by the dual-layer law (10)-(14) (paper-notes §8).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..functions import phi_into
from ..parameters import Params, param
from .base import Observer
from .momentum_rate import RATE_SOURCES, momentum_terms, source_residual


@njit(cache=True)
def _observer_step(M, C, G, dq, tau_prev, tau_true, data, b, src, c):
    p, w, w_prev, tau_raw, xi, v_f, s_o, e_vir, alpha, r_o, u_bar, tmp = (
        data[b[0, 0]:b[0, 1]], data[b[1, 0]:b[1, 1]], data[b[2, 0]:b[2, 1]],
        data[b[3, 0]:b[3, 1]], data[b[4, 0]:b[4, 1]], data[b[5, 0]:b[5, 1]],
        data[b[6, 0]:b[6, 1]], data[b[7, 0]:b[7, 1]], data[b[8, 0]:b[8, 1]],
        data[b[9, 0]:b[9, 1]], data[b[10, 0]:b[10, 1]], data[b[11, 0]:b[11, 1]])
    mode, L, h, T1, rho1, T2, rho2 = int(c[0]), c[1], c[2], c[3], c[4], c[5], c[6]
    beta_od, a_o, delta_od, gamma_o, eps_o, filt = c[7], c[8], c[9], c[10], c[11], c[12]
    n = p.shape[0]
    momentum_terms(M, C, G, dq, p, w)
    source_residual(mode, p, w_prev, tau_prev, tau_true, src, h, L, tau_raw)
    # Eq. (7), explicit Euler over the period that ended: xi_k = xi_{k-1} + h xi_dot_{k-1}.
    phi_into(e_vir, T1, rho1, tmp)
    for i in range(n):
        xi[i] += h * (w_prev[i] + tau_prev[i] - tmp[i] + v_f[i])
        e_vir[i] = xi[i] - p[i]
        s_o[i] = v_f[i] - tau_raw[i]
    # Eq. (8) injection and Eq. (14) low-pass (exact zero-order-hold update).
    phi_into(s_o, T2, rho2, tmp)
    per_joint = alpha.shape[0] > 1
    norm2 = 0.0
    for i in range(n):
        a_i = alpha[i] if per_joint else alpha[0]
        sgn = 1.0 if s_o[i] > 0 else (-1.0 if s_o[i] < 0 else 0.0)
        u = -a_i * sgn - tmp[i]
        u_bar[i] += filt * (u - u_bar[i])
        norm2 += u_bar[i] * u_bar[i]
        v_f[i] += h * u
    # Eqs. (10)-(13): dual-layer adaptation of alpha_o (clamped at 0).
    for j in range(alpha.shape[0]):
        mag = abs(u_bar[j]) if per_joint else math.sqrt(norm2)
        delta = alpha[j] - mag / a_o - eps_o
        if abs(delta) > delta_od:
            r_o[j] += h * gamma_o * abs(delta)
        beta = beta_od + r_o[j]
        sgn = 1.0 if delta > 0 else (-1.0 if delta < 0 else 0.0)
        alpha[j] = max(0.0, alpha[j] - h * beta * sgn)
    for i in range(n):
        w_prev[i] = w[i]


class ArbitraryTimeParams(Params):
    """Parameters of the arbitrary-time observer; defaults are the paper's (paper-notes §11)."""

    owner = "observer.arbitrary_time"
    T_o1: float = param(1.0, "positive", "s", "setting time of e_vir (Phi_1)")
    T_o2: float = param(1.0, "positive", "s", "setting time of s_o (Phi_2)")
    rho_o1: float = param(1 / 3, "open01", "", "exponent of Phi_1")
    rho_o2: float = param(1 / 3, "open01", "", "exponent of Phi_2")
    beta_od: float = param(0.1, "nonneg", "N m/s^2", "base adaptation rate beta_od (Eq. 11)")
    a_o: float = param(0.999, "open01", "", "margin a_o of Eq. (13)")
    delta_od: float = param(0.09, "nonneg", "N m/s", "dead band delta_od of Eq. (12)")
    gamma_o: float = param(470.0, "nonneg", "1/s", "growth rate gamma_o of Eq. (12)")
    eps_o: float = param(0.65, "positive", "N m/s", "offset eps_o of Eq. (13)")
    iota_o: float = param(1e-3, "positive", "s", "filter time constant iota_o of Eq. (14)")
    per_joint_gain: bool = param(False, doc="adapt one alpha_o per joint instead of a scalar")
    rate_source: str = param("backward_difference", doc="how p-dot is obtained",
                             choices=tuple(RATE_SOURCES))
    differentiator_gain: float = param(100.0, "positive", "N m/s",
                                       "Lipschitz gain L of the sliding_mode source")


class ArbitraryTimeObserver(Observer):
    """Yang-Hua-Li arbitrary-time sliding-mode force observer (Eqs. 7-14)."""

    name = "arbitrary_time"
    description = "the paper's arbitrary-time two-layer adaptive sliding-mode observer"
    Params = ArbitraryTimeParams

    def __init__(self, model, control_period, params=None) -> None:
        super().__init__(model, control_period, params)
        prm: ArbitraryTimeParams = self.params
        self.source = RATE_SOURCES[prm.rate_source](self.nv, self.h, prm.differentiator_gain)
        self.reads_true_torque = self.source.is_oracle  # type: ignore[misc]
        self._bounds = self.signals.bounds(
            ("p", "w", "w_prev", "tau_raw", "xi", "tau_ext_hat", "s_o", "e_vir", "alpha_o",
             "r_o", "u_bar", "tmp"))
        self._consts = np.array([self.source.mode, prm.differentiator_gain, self.h, prm.T_o1,
                                 prm.rho_o1, prm.T_o2, prm.rho_o2, prm.beta_od, prm.a_o,
                                 prm.delta_od, prm.gamma_o, prm.eps_o,
                                 -math.expm1(-self.h / prm.iota_o)])

    def signal_spec(self):
        n = self.nv
        k = n if self.params.per_joint_gain else 1
        return [("s_o", n, True), ("e_vir", n, True), ("alpha_o", k, True), ("r_o", k, True),
                ("u_bar", n, True), ("xi", n, False), ("tau_raw", n, False), ("p", n, False),
                ("w", n, False), ("w_prev", n, False), ("tmp", n, False)]

    def _reset(self, q, dq, terms) -> None:
        s = self.signals
        p, w, w_prev = s["p"], s["w"], s["w_prev"]
        momentum_terms(terms.M, terms.C, terms.G, dq, p, w)
        w_prev[:] = w
        self.signals["xi"][:] = p  # xi(0) = p(0): e_vir(0) = 0 (paper-notes §11)
        self.source.reset(p)

    def step(self, q, dq, tau_prev, M, C, G, tau_ext_true) -> None:
        if self.reads_true_torque and tau_ext_true is None:
            raise ValueError("the oracle momentum-rate source needs the true external torque")
        _observer_step(M, C, G, dq, tau_prev,
                       tau_ext_true if tau_ext_true is not None else tau_prev,
                       self.signals.data, self._bounds, self.source.state, self._consts)
