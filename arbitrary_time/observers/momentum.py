r"""Classical generalized-momentum observer (De Luca et al.), the first-order baseline.

.. math:: r = K\Big(p(t) - p(0) - \int_0^t (C^T\dot q - G + \tau + r)\,ds\Big), \qquad
          \hat\tau_{ext} = r

so that :math:`\dot r = K(\tau_{ext} - r)`: each joint converges exponentially with time
constant 1/K.
"""

from __future__ import annotations

from numba import njit

from ..parameters import Params, param
from .base import Observer
from .momentum_rate import momentum_terms


@njit(cache=True)
def _momentum_observer_step(p, w, w_prev, tau_prev, p0, integral, r, h, K):
    for i in range(p.shape[0]):
        integral[i] += h * (w_prev[i] + tau_prev[i] + r[i])
        r[i] = K * (p[i] - p0[i] - integral[i])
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

    def signal_spec(self):
        n = self.nv
        return [("p", n, False), ("w", n, False), ("w_prev", n, False), ("p0", n, False),
                ("integral", n, False)]

    def _reset(self, q, dq, terms) -> None:
        s = self.signals
        momentum_terms(terms.M, terms.C, terms.G, dq, s["p0"], s["w_prev"])

    def step(self, q, dq, tau_prev, M, C, G, tau_ext_true) -> None:
        s = self.signals
        p, w, w_prev = s["p"], s["w"], s["w_prev"]
        momentum_terms(M, C, G, dq, p, w)
        _momentum_observer_step(p, w, w_prev, tau_prev, s["p0"], s["integral"],
                                self.tau_ext_hat, self.h, self.params.gain)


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

    def step(self, q, dq, tau_prev, M, C, G, tau_ext_true) -> None:
        pass
