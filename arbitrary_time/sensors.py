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

Extensions for real arms (docs/paper-notes.md §16; off unless set, or set by a
:mod:`~arbitrary_time.drive_presets` preset): ``velocity`` = ``lowpass`` / ``levant`` /
``kalman`` runs the :class:`~arbitrary_time.velocity_chain.VelocityChain` on the measured q;
``drive_rate = true`` samples the encoder and runs the chain at every plant step (the drive's
own rate) and hands the controller the latest sample; ``torque_quantum`` rounds the applied
torque to multiples of that step [N m].
"""

from __future__ import annotations

import math

import numpy as np

from .drive_presets import PRESETS
from .exceptions import ConfigError
from .model import RobotModel
from .parameters import Params, param
from .velocity_chain import CHAINS, VelocityChain

OWNER = "sensor"


class SensorParams(Params):
    """Measurement and actuation of the drives (defaults: exact, immediate)."""

    owner = OWNER
    encoder_counts: int = param(0, "nonneg", "counts/rev",
                                "encoder resolution quantizing q (0 = exact)")
    noise_q: float = param(0.0, "nonneg", "rad", "std of Gaussian position noise")
    noise_dq: float = param(0.0, "nonneg", "rad/s", "std of Gaussian velocity noise")
    preset: str = param("ideal", doc="drive preset filling in the keys it sets (explicit "
                                     "keys win; see drive presets below)",
                        choices=tuple(PRESETS))
    velocity: str = param("measured", doc="'difference' = (q_k - q_{k-1}) / h of the measured "
                                          "q; EXTENSIONS: 'lowpass', 'levant', 'kalman' filter "
                                          "it (the velocity chain)",
                          choices=("measured", *CHAINS))
    velocity_cutoff: float = param(100.0, "positive", "Hz",
                                   "cutoff of the 'lowpass' velocity filter")
    levant_bound: float = param(1e3, "positive", "rad/s^3",
                                "bound L on |q^(3)| of the 'levant' velocity differentiator")
    kalman_accel: float = param(1.0, "positive", "rad/s^2",
                                "std of the white acceleration of the 'kalman' estimator")
    drive_rate: bool = param(False, doc="EXTENSION: sample q and run the velocity chain at "
                                        "every plant step (the drive's rate)")
    delay: int = param(0, "nonneg", "periods", "measurement delay in control periods")
    actuation_delay: int = param(0, "nonneg", "periods", "torque delay in control periods")
    torque_quantum: float = param(0.0, "nonneg", "N m",
                                  "EXTENSION: applied torque rounded to this step (0 = exact)")

    def is_ideal(self) -> bool:
        """True when the observer and controller see the exact, current state."""
        return self.encoder_counts == 0 and self.noise_q == 0 and self.noise_dq == 0 \
            and self.velocity == "measured" and self.delay == 0

    @property
    def position_noise_std(self) -> float:
        """Std of the measured q's error [rad]: the encoder's Δ/√12 and ``noise_q``."""
        return math.hypot(self.quantum / math.sqrt(12.0), self.noise_q)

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
        drive_period: the period of :meth:`sample` with ``drive_rate`` (default h).
    """

    def __init__(self, params: SensorParams, model: RobotModel, h: float, seed: int,
                 q_out: np.ndarray, dq_out: np.ndarray, drive_period: float | None = None
                 ) -> None:
        if not model.is_vector_space and (params.encoder_counts or
                                          params.velocity != "measured"):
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
        self.drive_period = float(drive_period or h) if params.drive_rate else self.h
        self.chain = None if params.velocity in ("measured", "difference") else VelocityChain(
            params.velocity, model.nv, self.drive_period, cutoff=params.velocity_cutoff,
            levant_bound=params.levant_bound, accel_std=params.kalman_accel,
            noise_std=params.position_noise_std)
        self._q_now = np.zeros(model.nq)  # the drive's latest sample
        self._dq_now = np.zeros(model.nv)
        self._first = True

    def sample(self, q: np.ndarray, dq: np.ndarray) -> None:
        """One drive sample of the true (q, q̇): quantize, add noise, run the velocity chain."""
        prm, nv = self.params, self.model.nv
        q_m, dq_m = self._q_now, self._dq_now
        if prm.noise_q > 0:
            noise = self.rng.normal(0.0, prm.noise_q, nv)
            q_m[:] = q + noise if self.model.is_vector_space else self.model.integrate(q, noise)
        else:
            q_m[:] = q
        if prm.encoder_counts:
            step = prm.quantum
            q_m[:] = step * np.round(q_m / step)
        if self.chain is not None:
            dq_m[:] = self.chain.update(q_m)
        elif prm.velocity == "difference":
            dq_m[:] = 0.0 if self._first else (q_m - self._q_prev) / self.drive_period
            self._q_prev[:] = q_m
        else:
            dq_m[:] = dq
        if prm.noise_dq > 0:
            dq_m += self.rng.normal(0.0, prm.noise_dq, nv)
        self._first = False

    def measure(self, k: int, q: np.ndarray, dq: np.ndarray) -> None:
        """Measure step k (sampling the true (q, q̇) unless the drive samples on its own at
        every plant step); write the measurement of step k - delay.
        """
        prm = self.params
        if not prm.drive_rate or k == 0:
            self.sample(q, dq)
        slot = k % (prm.delay + 1)
        self._q_ring[slot] = self._q_now
        self._dq_ring[slot] = self._dq_now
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
