r"""Sensors and actuation as drives have them: encoders, noise, differenced velocity, delays.

At control step :math:`k` (period h) the drive measures

.. math::
    \tilde q_k = \Delta\,\mathrm{round}\big((q_k + n_{q,k})/\Delta\big), \quad
    \Delta = 2\pi / \text{encoder\_counts},

    \tilde{\dot q}_k = \dot q_k + n_{\dot q,k} \quad\text{(velocity = "measured")}, \qquad
    \tilde{\dot q}_k = (\tilde q_k - \tilde q_{k-1}) / h + n_{\dot q,k}
    \quad\text{(velocity = "difference", 0 at k = 0)},

with Gaussian :math:`n_q, n_{\dot q}` (standard deviations ``noise_q`` [rad], ``noise_dq``
[rad/s]) drawn from the run's ``seed`` (q first, then q̇, each step). The observer and the
controller receive the measurement taken ``delay`` periods earlier (the first one until then);
the plant receives the torque commanded ``actuation_delay`` periods earlier (zero until then).
Quantization uses the same step for prismatic joints (in metres) and needs joint coordinates
(no continuous joints).
"""

from __future__ import annotations

import math

import numpy as np

from .exceptions import ConfigError
from .model import RobotModel
from .parameters import Params, param

OWNER = "sensor"


class SensorParams(Params):
    """Measurement and actuation of the drives (defaults: exact, immediate)."""

    owner = OWNER
    encoder_counts: int = param(0, "nonneg", "counts/rev",
                                "encoder resolution quantizing q (0 = exact)")
    noise_q: float = param(0.0, "nonneg", "rad", "std of Gaussian position noise")
    noise_dq: float = param(0.0, "nonneg", "rad/s", "std of Gaussian velocity noise")
    velocity: str = param("measured", doc="'difference' = (q_k - q_{k-1}) / h of the measured q",
                          choices=("measured", "difference"))
    delay: int = param(0, "nonneg", "periods", "measurement delay in control periods")
    actuation_delay: int = param(0, "nonneg", "periods", "torque delay in control periods")

    def is_ideal(self) -> bool:
        """True when the observer and controller see the exact, current state."""
        return self.encoder_counts == 0 and self.noise_q == 0 and self.noise_dq == 0 \
            and self.velocity == "measured" and self.delay == 0

    @property
    def quantum(self) -> float:
        """Encoder step 2π/counts [rad] (0 when exact)."""
        return 2.0 * math.pi / self.encoder_counts if self.encoder_counts else 0.0


class Sensor:
    """Produces the measured (q̃, q̇̃) of each control step into ``q_out``, ``dq_out``.

    Args:
        params: the sensor's parameters.
        model: the robot (its configuration arithmetic for noise on non-Euclidean joints).
        h: control period [s].
        seed: seed of the noise generator.
        q_out, dq_out: where the delayed measurement is written (e.g. recorded signals).
    """

    def __init__(self, params: SensorParams, model: RobotModel, h: float, seed: int,
                 q_out: np.ndarray, dq_out: np.ndarray) -> None:
        if not model.is_vector_space and (params.encoder_counts or
                                          params.velocity == "difference"):
            raise ConfigError("encoder quantization and differenced velocity need joint "
                              "coordinates; this robot has continuous joints (nq != nv)",
                              OWNER)
        self.params, self.model, self.h = params, model, float(h)
        self.rng = np.random.default_rng(seed)
        self.q_out, self.dq_out = q_out, dq_out
        d = params.delay
        self._q_ring = np.zeros((d + 1, model.nq))
        self._dq_ring = np.zeros((d + 1, model.nv))
        self._q_prev = np.zeros(model.nq)

    def measure(self, k: int, q: np.ndarray, dq: np.ndarray) -> None:
        """Measure the true (q, q̇) of step k; write the measurement of step k - delay."""
        prm, nv = self.params, self.model.nv
        slot = k % (prm.delay + 1)
        q_m, dq_m = self._q_ring[slot], self._dq_ring[slot]
        if prm.noise_q > 0:
            noise = self.rng.normal(0.0, prm.noise_q, nv)
            q_m[:] = q + noise if self.model.is_vector_space else self.model.integrate(q, noise)
        else:
            q_m[:] = q
        if prm.encoder_counts:
            step = prm.quantum
            q_m[:] = step * np.round(q_m / step)
        if prm.velocity == "difference":
            dq_m[:] = (q_m - self._q_prev) / self.h if k else 0.0
            self._q_prev[:] = q_m
        else:
            dq_m[:] = dq
        if prm.noise_dq > 0:
            dq_m += self.rng.normal(0.0, prm.noise_dq, nv)
        old = (k - prm.delay) % (prm.delay + 1) if k >= prm.delay else 0
        self.q_out[:] = self._q_ring[old]
        self.dq_out[:] = self._dq_ring[old]


class ActuationDelay:
    """The torque reaching the plant: the command of ``periods`` control steps earlier.

    ``push(tau)`` stores step k's command and returns the one to apply (zeros for k < periods).
    """

    def __init__(self, periods: int, nv: int) -> None:
        self.periods = int(periods)
        self._ring = np.zeros((self.periods + 1, nv))
        self._k = 0

    def push(self, tau: np.ndarray) -> np.ndarray:
        n = self.periods + 1
        self._ring[self._k % n] = tau
        self._k += 1
        return self._ring[self._k % n]
