r"""Classical generalized-momentum observer (De Luca et al.), the first-order baseline.

.. math:: r = K\Big(p(t) - p(0) - \int_0^t (C^T\dot q - G + \tau + r)\,ds\Big), \qquad
          \hat\tau_{ext} = r

so that :math:`\dot r = K(\tau_{ext} - r)`: each joint converges exponentially with time
constant 1/K.
"""

from __future__ import annotations

from numba import njit

from ..layout import pack_constants, view
from ..parameters import Params, param
from .base import Observer
from .momentum_rate import momentum_terms

LAYOUT = ("tau_ext_hat", "p", "w", "w_prev", "p0", "integral")
TAU_EXT_HAT, P, W, W_PREV, P0, INTEGRAL = range(6)
CONSTANTS = ("gain", "h")
GAIN, H = range(2)


@njit(cache=True)
def _momentum_observer_step(M, C, G, dq, tau_prev, data, b, c):
    p, w, w_prev = view(data, b, P), view(data, b, W), view(data, b, W_PREV)
    p0, integral, r = view(data, b, P0), view(data, b, INTEGRAL), view(data, b, TAU_EXT_HAT)
    momentum_terms(M, C, G, dq, p, w)
    for i in range(p.shape[0]):
        integral[i] += c[H] * (w_prev[i] + tau_prev[i] + r[i])
        r[i] = c[GAIN] * (p[i] - p0[i] - integral[i])
        w_prev[i] = w[i]


class MomentumParams(Params):
    """Gain of the classical momentum observer."""

    owner = "observer.momentum"
    gain: float = param(50.0, "positive", "1/s", "observer gain K (time constant 1/K)")


class MomentumObserver(Observer):
    """First-order generalized-momentum observer (exponential convergence at rate K)."""

    name = "momentum"
    description = "classical first-order generalized-momentum observer (gain K)"
    Params = MomentumParams
    LAYOUT = LAYOUT
    CONSTANTS = CONSTANTS

    def __init__(self, model, control_period, params=None) -> None:
        super().__init__(model, control_period, params)
        self._bounds = self.signals.bounds(LAYOUT)
        self._consts = pack_constants(CONSTANTS, self.params, h=self.h)

    def signal_spec(self):
        n = self.nv
        return [("p", n, False, "scratch"), ("w", n, False, "scratch"), ("w_prev", n, False),
                ("p0", n, False), ("integral", n, False)]

    def _reset(self, q, dq, terms) -> None:
        s = self.signals
        momentum_terms(terms.M, terms.C, terms.G, dq, s["p0"], s["w_prev"])

    def step(self, q, dq, tau_prev, M, C, G, tau_ext) -> None:
        _momentum_observer_step(M, C, G, dq, tau_prev, self.signals.data, self._bounds,
                                self._consts)

    def reference_step(self, q, dq, tau_prev, M, C, G, tau_ext) -> None:
        """r = K (p - p(0) - ∫ (C^T q' - G + tau + r) dt), the integral by explicit Euler."""
        s, K, h = self.signals, self.params.gain, self.h
        r = s["tau_ext_hat"]
        s["p"][:], s["w"][:] = M @ dq, C.T @ dq - G
        s["integral"][:] = s["integral"] + h * (s["w_prev"] + tau_prev + r)
        r[:] = K * (s["p"] - s["p0"] - s["integral"])
        s["w_prev"][:] = s["w"]


class NoObserverParams(Params):
    """The zero observer has no parameters."""

    owner = "observer.none"


class NoObserver(Observer):
    r"""No estimation: :math:`\hat\tau_{ext} = 0` (pure motion control)."""

    name = "none"
    description = "no force estimation (tau_ext_hat = 0)"
    Params = NoObserverParams

    def _reset(self, q, dq, terms) -> None:
        pass

    def step(self, q, dq, tau_prev, M, C, G, tau_ext) -> None:
        pass

    def reference_step(self, q, dq, tau_prev, M, C, G, tau_ext) -> None:
        pass
