r"""The velocity chain of a drive: measured positions in, a velocity estimate out (extension).

Run once per drive sample (period :math:`h_d`) on the measured position :math:`\tilde q_k`:

* ``difference``: :math:`\hat v_k = (\tilde q_k - \tilde q_{k-1})/h_d` (0 at k = 0);
* ``lowpass``: the difference through a first-order low-pass of cutoff :math:`f_c`,
  :math:`\hat v_k = \hat v_{k-1} + a\,((\tilde q_k - \tilde q_{k-1})/h_d - \hat v_{k-1})`,
  :math:`a = 1 - e^{-2\pi f_c h_d}` (exact zero-order-hold update; group delay
  :math:`\approx h_d/2 + 1/(2\pi f_c)` at low frequency);
* ``levant``: Levant's filtering differentiator (order 2, filtering order 1) on
  :math:`\tilde q`, :math:`\hat v = z_1` after the update with :math:`\tilde q_k`
  (paper-notes §16);
  ``levant_bound`` L bounds :math:`|q^{(3)}|` [rad/s³];
* ``kalman``: the steady-state Kalman filter of a constant-velocity model with white
  acceleration (the α-β filter, Kalata 1984): predict :math:`q^- = \hat q + h_d\hat v`, correct
  with :math:`r = \tilde q_k - q^-`: :math:`\hat q = q^- + \alpha r`,
  :math:`\hat v \mathrel{+}= \beta r/h_d`, with the tracking index
  :math:`\lambda = \sigma_a h_d^2/\sigma_n` (``kalman_accel`` σa [rad/s²], σn the encoder's
  Δ/√12 plus ``noise_q``), :math:`r_\lambda = (4 + \lambda - \sqrt{8\lambda + \lambda^2})/4`,
  :math:`\alpha = 1 - r_\lambda^2`, :math:`\beta = 2(2 - \alpha) - 4\sqrt{1 - \alpha}`.

Not in the paper, which assumes the exact q̇; docs/paper-notes.md §16 derives the gains and
delays, and docs/results/real_arm.md (``examples/real_arm_results.py``) measures them.
"""

from __future__ import annotations

import math

import numpy as np

from .exceptions import ParameterError
from .observers.momentum_rate import levant_gains, levant_update

#: velocity estimates computed from the measured position (``measured`` reads the drive's q̇)
CHAINS = ("difference", "lowpass", "levant", "kalman")
LEVANT_ORDER, LEVANT_FILTERING = 2, 1  # z_0 ≈ q, z_1 ≈ q̇, z_2 ≈ q̈; one integral of filtering


def alpha_beta_gains(accel_std: float, noise_std: float, h: float) -> tuple[float, float]:
    r"""Steady-state Kalman gains (α, β) of the constant-velocity model (Kalata 1984)."""
    if noise_std <= 0.0:
        return 1.0, 1.0  # exact positions: the filter reduces to the difference
    lam = accel_std * h * h / noise_std
    r = (4.0 + lam - math.sqrt(8.0 * lam + lam * lam)) / 4.0
    alpha = 1.0 - r * r
    return alpha, 2.0 * (2.0 - alpha) - 4.0 * math.sqrt(1.0 - alpha)


class VelocityChain:
    """The velocity estimate ``v`` [rad/s] of each joint from measured positions.

    Args:
        kind: one of :data:`CHAINS`.
        nv: joints.
        h: drive sample period h_d [s].
        cutoff: low-pass cutoff f_c [Hz] (``lowpass``).
        levant_bound: L [rad/s³] (``levant``).
        accel_std, noise_std: σa [rad/s²] and σn [rad] (``kalman``).
    """

    def __init__(self, kind: str, nv: int, h: float, *, cutoff: float = 0.0,
                 levant_bound: float = 0.0, accel_std: float = 0.0,
                 noise_std: float = 0.0) -> None:
        if kind not in CHAINS:
            raise ParameterError("velocity", kind, f"one of {list(CHAINS)}", "sensor")
        if kind == "lowpass" and cutoff <= 0:
            raise ParameterError("velocity_cutoff", cutoff, "> 0 [Hz] for velocity = lowpass",
                                 "sensor")
        self.kind, self.nv, self.h = kind, nv, float(h)
        self.v = np.zeros(nv)
        self._q_prev = np.zeros(nv)
        self._a = -math.expm1(-2.0 * math.pi * cutoff * self.h) if kind == "lowpass" else 0.0
        n = LEVANT_ORDER + LEVANT_FILTERING
        gains: tuple[np.ndarray, np.ndarray] = levant_gains(n, levant_bound) \
            if kind == "levant" else (np.zeros(n + 1), np.zeros(n + 1))
        self._kappa, self._expo = gains
        self._x = np.zeros((nv, n + 1))
        self._alpha, self._beta = alpha_beta_gains(accel_std, noise_std, self.h)
        self._started = False

    def reset(self) -> None:
        """Forget every sample (the next :meth:`update` starts the chain)."""
        self._started = False
        self.v[:] = 0.0

    def update(self, q: np.ndarray) -> np.ndarray:
        """Take the position sample q [rad]; returns the velocity estimate (``self.v``)."""
        h, v = self.h, self.v
        if not self._started:
            self._started = True
            self._q_prev[:] = q
            v[:] = 0.0
            self._x[:] = 0.0
            self._x[:, LEVANT_FILTERING] = q  # z_0 = q(0); the filter state w_1 = 0
            return v
        if self.kind == "difference":
            v[:] = (q - self._q_prev) / h
        elif self.kind == "lowpass":
            v += self._a * ((q - self._q_prev) / h - v)
        elif self.kind == "levant":
            for i in range(self.nv):
                levant_update(self._x[i], q[i], self._kappa, self._expo, LEVANT_FILTERING, h)
                v[i] = self._x[i, LEVANT_FILTERING + 1]
        else:  # kalman: q_hat kept in _q_prev
            predicted = self._q_prev + h * v
            r = q - predicted
            v += self._beta / h * r
            self._q_prev[:] = predicted + self._alpha * r
            return v
        self._q_prev[:] = q
        return v
