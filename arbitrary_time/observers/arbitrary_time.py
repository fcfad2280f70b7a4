r"""The paper's arbitrary-time force observer with its two-layer adaptive gain (Eqs. 7-14).

.. math::
    e_{vir} = \xi - p, \quad
    \dot\xi = C^T\dot q - G + \tau - \Phi_1(e_{vir}) + v_F, \quad
    s_o = v_F - \tau_{raw}, \quad
    \dot v_F = -\alpha_o\,\mathrm{sign}(s_o) - \Phi_2(s_o), \quad \hat\tau_{ext} = v_F

with :math:`\alpha_o` adapted by the dual-layer law (10)-(14) (paper-notes §8).

Extension beyond the paper (off by default): with ``freeze_on_saturation`` the adaptation
(10)-(12) stops, :math:`\dot\alpha_o = \dot r_o = 0`, over every period whose applied torque
was clipped at the actuator limits, so that αo does not wind up while the controller cannot
act (see ``docs/robustness.md``). With ``implicit_gain_update`` (also off by default) Eq. (10)
is advanced by implicit instead of explicit Euler: αo lands on δo = 0 when one step of h βo
reaches it, which removes the numerical chatter of αo that grows with ro (paper-notes §8).
With ``implicit_injection`` (off by default) the sign term of Eq. (8) is advanced the same
way: v_F lands on τ_raw when one step of h αo reaches it, which removes the estimate's discrete
chatter of about αo h per joint (paper-notes §13). For sampled loops (extensions, off by
default, paper-notes §17): ``phi_step = "exact"`` replaces the explicit steps of Φ1 and Φ2 by
their exact flows over h (consistent discretization), and ``phi_cap`` c > 0 bounds the
exponential of Φ1, Φ2 at e^c.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..functions import (
    capped_phi_flow,
    capped_phi_into,
    phi_flow_rate_into,
    phi_into,
    phi_reference,
)
from ..layout import pack_constants, view
from ..parameters import Params, param
from .base import Observer
from .momentum_rate import RATE_SOURCES, momentum_terms, source_residual

#: buffer layout of the compiled step (rows of ``bounds``)
LAYOUT = ("p", "w", "w_prev", "tau_raw", "xi", "tau_ext_hat", "s_o", "e_vir", "alpha_o",
          "r_o", "u_bar", "phi1_e_vir", "phi2_s_o", "saturated")
(P, W, W_PREV, TAU_RAW, XI, TAU_EXT_HAT, S_O, E_VIR, ALPHA_O, R_O, U_BAR, PHI1_E_VIR,
 PHI2_S_O, SATURATED) = range(14)
#: constants of the compiled step: parameters by their field names, then derived values;
#: the rate source's own constants follow them in the same vector
CONSTANTS = ("T_o1", "rho_o1", "T_o2", "rho_o2", "beta_od", "a_o", "delta_od", "gamma_o",
             "eps_o", "differentiator_gain", "h", "source_mode", "filter_gain",
             "freeze_on_saturation", "implicit_gain_update", "implicit_injection",
             "exact_flow", "phi_cap")
(T_O1, RHO_O1, T_O2, RHO_O2, BETA_OD, A_O, DELTA_OD, GAMMA_O, EPS_O, DIFFERENTIATOR_GAIN, H,
 SOURCE_MODE, FILTER_GAIN, FREEZE_ON_SATURATION, IMPLICIT_GAIN_UPDATE,
 IMPLICIT_INJECTION, EXACT_FLOW, PHI_CAP) = range(18)
N_CONSTANTS = len(CONSTANTS)


@njit(cache=True)
def _phi_term(x, h, T, rho, exact, cap, out):
    """Φ(x) of the explicit step, or the mean rate of its exact flow over h (extensions)."""
    if exact:
        phi_flow_rate_into(x, h, T, rho, cap, out)
    else:
        if cap > 0.0:
            capped_phi_into(x, T, rho, cap, out)
        else:
            phi_into(x, T, rho, out)


@njit(cache=True)
def _observer_step(M, C, G, dq, tau_prev, tau_ext, data, b, src, c):
    p, w, w_prev, tau_raw = view(data, b, P), view(data, b, W), view(data, b, W_PREV), \
        view(data, b, TAU_RAW)
    xi, v_f, s_o, e_vir = view(data, b, XI), view(data, b, TAU_EXT_HAT), view(data, b, S_O), \
        view(data, b, E_VIR)
    alpha, r_o, u_bar = view(data, b, ALPHA_O), view(data, b, R_O), view(data, b, U_BAR)
    phi1_e_vir, phi2_s_o = view(data, b, PHI1_E_VIR), view(data, b, PHI2_S_O)
    sc = c[N_CONSTANTS:]  # the rate source's constants
    h = c[H]
    frozen = c[FREEZE_ON_SATURATION] != 0.0 and view(data, b, SATURATED)[0] != 0.0  # anti-windup
    n = p.shape[0]
    momentum_terms(M, C, G, dq, p, w)
    source_residual(int(c[SOURCE_MODE]), p, w, w_prev, tau_prev, tau_ext, src, sc, h,
                    c[DIFFERENTIATOR_GAIN], tau_raw)
    # Eq. (7), explicit Euler over the period that ended: xi_k = xi_{k-1} + h xi_dot_{k-1}.
    exact, cap = c[EXACT_FLOW] != 0.0, c[PHI_CAP]
    _phi_term(e_vir, h, c[T_O1], c[RHO_O1], exact, cap, phi1_e_vir)
    for i in range(n):
        xi[i] += h * (w_prev[i] + tau_prev[i] - phi1_e_vir[i] + v_f[i])
        e_vir[i] = xi[i] - p[i]
        s_o[i] = v_f[i] - tau_raw[i]
    # Eq. (8) injection and Eq. (14) low-pass (exact zero-order-hold update).
    _phi_term(s_o, h, c[T_O2], c[RHO_O2], exact, cap, phi2_s_o)
    per_joint = alpha.shape[0] > 1
    implicit = c[IMPLICIT_INJECTION] != 0.0
    norm2 = 0.0
    for i in range(n):
        a_i = alpha[i] if per_joint else alpha[0]
        z = s_o[i] - h * phi2_s_o[i] if implicit else s_o[i]
        if implicit and abs(z) <= h * a_i:
            u = -z / h - phi2_s_o[i]  # implicit Euler: v_F lands on tau_raw (s_o -> 0)
        else:
            u = -a_i * (1.0 if z > 0 else (-1.0 if z < 0 else 0.0)) - phi2_s_o[i]
        u_bar[i] += c[FILTER_GAIN] * (u - u_bar[i])
        norm2 += u_bar[i] * u_bar[i]
        v_f[i] += h * u
    # Eqs. (10)-(13): dual-layer adaptation of alpha_o (clamped at 0); none while frozen.
    for j in range(0 if frozen else alpha.shape[0]):
        mag = abs(u_bar[j]) if per_joint else math.sqrt(norm2)
        delta = alpha[j] - mag / c[A_O] - c[EPS_O]
        if abs(delta) > c[DELTA_OD]:
            r_o[j] += h * c[GAMMA_O] * abs(delta)
        beta = c[BETA_OD] + r_o[j]
        if c[IMPLICIT_GAIN_UPDATE] != 0.0 and abs(delta) <= h * beta:
            alpha[j] = max(0.0, alpha[j] - delta)  # implicit Euler: lands on delta_o = 0
        else:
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
    levant_bound: float = param(1000.0, "positive", "N m/s^n",
                                "bound L on |f^(n+1)| of the levant sources' input f "
                                "(sigma: |d^n tau_ext/dt^n|; p, order 1: |p''|)")
    differentiator_order: int = param(2, "positive", "",
                                      "order n_d of the levant sources (n_d + n_f <= 7)")
    filtering_order: int = param(1, "positive", "", "filtering order n_f of levant_filtering")
    differentiator_input: str = param("sigma", doc="what the levant sources differentiate: "
                                                   "sigma = p - int(w + tau) dt (sigma' = "
                                                   "tau_ext), or p itself (paper-literal)",
                                      choices=("sigma", "p"))
    freeze_on_saturation: bool = param(False, doc="EXTENSION beyond the paper: stop the alpha_o "
                                                  "adaptation while the torque is saturated")
    implicit_gain_update: bool = param(False, doc="EXTENSION beyond the paper: advance Eq. (10) "
                                                  "by implicit Euler, alpha_o landing on "
                                                  "delta_o = 0 when a step h beta_o reaches it "
                                                  "instead of stepping past it (no numerical "
                                                  "chatter)")
    implicit_injection: bool = param(False, doc="EXTENSION beyond the paper: advance the sign "
                                                "term of Eq. (8) by implicit Euler, v_F "
                                                "landing on tau_raw (s_o = 0) when a step "
                                                "h alpha_o reaches it instead of stepping "
                                                "past it (no discrete chatter of the "
                                                "estimate)")
    residual_delay: float = param(0.0, "nonneg", "s", "EXTENSION beyond the paper: age of the "
                                                      "measured velocity (the velocity chain's "
                                                      "delay); the levant sources' sigma ends "
                                                      "its integral that much earlier")
    phi_step: str = param("euler", doc="EXTENSION beyond the paper: 'exact' advances the Phi_1 "
                                       "and Phi_2 terms by their exact flow over h "
                                       "(consistent discretization) instead of explicit Euler",
                          choices=("euler", "exact"))
    phi_cap: float = param(0.0, "nonneg", "", "EXTENSION beyond the paper: bound the "
                                              "exponential of Phi_1, Phi_2 at exp(phi_cap) "
                                              "(0 = the paper's unbounded Phi)")


class ArbitraryTimeObserver(Observer):
    """Yang-Hua-Li arbitrary-time sliding-mode force observer (Eqs. 5-14, paper-notes §6-§8)."""

    name = "arbitrary_time"
    description = "the paper's arbitrary-time two-layer adaptive sliding-mode observer"
    Params = ArbitraryTimeParams
    LAYOUT = LAYOUT
    CONSTANTS = CONSTANTS

    def __init__(self, model, control_period, params=None) -> None:
        super().__init__(model, control_period, params)
        prm: ArbitraryTimeParams = self.params
        self.source = RATE_SOURCES[prm.rate_source](self.nv, self.h, prm)
        self.reads_true_torque = self.source.is_oracle  # type: ignore[misc]
        self._bounds = self.signals.bounds(LAYOUT)
        self._consts = np.concatenate([
            pack_constants(CONSTANTS, prm, h=self.h, source_mode=self.source.mode,
                           filter_gain=-math.expm1(-self.h / prm.iota_o),
                           exact_flow=float(prm.phi_step == "exact")), self.source.consts])

    @classmethod
    def designed_bounds(cls, params, result):
        """s_o within T_o2 (Theorem 1), e_vir within T_o1 + T_o2."""
        return {"s_o": (float(params["T_o2"]), "T_o2"),
                "e_vir": (float(params["T_o1"]) + float(params["T_o2"]), "T_o1 + T_o2")}

    def signal_spec(self):
        n = self.nv
        k = n if self.params.per_joint_gain else 1
        return [("s_o", n, True, "scratch"), ("e_vir", n, True), ("alpha_o", k, True),
                ("r_o", k, True), ("u_bar", n, True), ("xi", n, False),
                ("tau_raw", n, False, "scratch"), ("p", n, False, "scratch"),
                ("w", n, False, "scratch"), ("w_prev", n, False),
                ("phi1_e_vir", n, False, "scratch"), ("phi2_s_o", n, False, "scratch")]

    def _reset(self, q, dq, terms) -> None:
        s = self.signals
        p, w, w_prev = s["p"], s["w"], s["w_prev"]
        momentum_terms(terms.M, terms.C, terms.G, dq, p, w)
        w_prev[:] = w
        self.signals["xi"][:] = p  # xi(0) = p(0): e_vir(0) = 0 (paper-notes §6)
        self.source.reset(p)

    def step(self, q, dq, tau_prev, M, C, G, tau_ext) -> None:
        if self.reads_true_torque and tau_ext is None:
            raise ValueError("the oracle momentum-rate source needs the true external torque")
        _observer_step(M, C, G, dq, tau_prev, tau_ext if tau_ext is not None else tau_prev,
                       self.signals.data, self._bounds, self.source.state, self._consts)

    def _reference_phi(self, x, T, rho):
        """Φ(x), bounded at e^cap, or (x − exact_phi_flow(x, h))/h (paper-notes §17)."""
        prm = self.params
        if prm.phi_step == "exact":
            return (x - capped_phi_flow(x, self.h, T, rho, prm.phi_cap)) / self.h
        u = float(np.linalg.norm(x)) ** rho
        if prm.phi_cap > 0 and u > prm.phi_cap:
            return math.exp(prm.phi_cap) / (T * rho * u) * x  # ‖Φ_c‖ = e^c ‖x‖^(1-ρ)/(Tρ)
        return phi_reference(x, T, rho)

    def reference_step(self, q, dq, tau_prev, M, C, G, tau_ext) -> None:
        """:meth:`step` in plain numpy, equation by equation (the compiled step's twin)."""
        s, prm, h = self.signals, self.params, self.h
        p, w_prev = M @ dq, s["w_prev"].copy()
        s["p"][:], s["w"][:] = p, C.T @ dq - G                       # p = M q', w = C^T q' - G
        s["tau_raw"][:] = self.source.reference_residual(p, s["w"], w_prev, tau_prev,
                                                         tau_ext)                      # (5)
        v_f, alpha = s["tau_ext_hat"], s["alpha_o"]
        # (7) xi' = C^T q' - G + tau - Phi_1(e_vir) + v_F, explicit Euler over the last period
        s["phi1_e_vir"][:] = self._reference_phi(s["e_vir"], prm.T_o1, prm.rho_o1)
        s["xi"][:] = s["xi"] + h * (w_prev + tau_prev - s["phi1_e_vir"] + v_f)
        s["e_vir"][:] = s["xi"] - p                        # e_vir = xi - x2 (after Eq. 6)
        s["s_o"][:] = v_f - s["tau_raw"]             # s_o = e_vir' + Phi_1 = v_F - tau_raw (Thm 1)
        # (8) v_F' = -alpha_o sign(s_o) - Phi_2(s_o)
        s["phi2_s_o"][:] = self._reference_phi(s["s_o"], prm.T_o2, prm.rho_o2)
        u = -alpha * np.sign(s["s_o"]) - s["phi2_s_o"]
        if prm.implicit_injection:  # implicit Euler: sign(s_o) in Sgn(s_o(k+1)), s_o(k+1|k) = z
            z = s["s_o"] - h * s["phi2_s_o"]
            u = np.where(np.abs(z) <= h * alpha, -z / h, -alpha * np.sign(z)) - s["phi2_s_o"]
        # (14) iota_o u_bar' = u - u_bar, exact zero-order-hold update
        s["u_bar"][:] = s["u_bar"] + -math.expm1(-h / prm.iota_o) * (u - s["u_bar"])
        v_f[:] = v_f + h * u
        s["w_prev"][:] = s["w"]
        if prm.freeze_on_saturation and self.saturated[0]:
            return  # extension beyond the paper: no adaptation over a saturated period
        # (13) delta_o = alpha_o - |u_bar| / a_o - eps_o
        mag = np.abs(s["u_bar"]) if alpha.size > 1 else np.linalg.norm(s["u_bar"])
        delta = alpha - mag / prm.a_o - prm.eps_o
        # (12) r_o' = gamma_o |delta_o| outside the dead band delta_od
        s["r_o"][:] = s["r_o"] + np.where(np.abs(delta) > prm.delta_od,
                                          h * prm.gamma_o * np.abs(delta), 0.0)
        beta = prm.beta_od + s["r_o"]                                 # (11)
        step = h * beta * np.sign(delta)                             # (10), explicit Euler
        if prm.implicit_gain_update:  # implicit Euler: alpha_o' in -beta_o Sgn(delta_o(k+1))
            step = np.where(np.abs(delta) <= h * beta, delta, step)
        alpha[:] = np.maximum(0.0, alpha - step)                     # clamped at 0
