r"""Refuse, before the first step, a sensor chain that the observer's explicit Φ2 step cannot take.

With the default ``backward_difference`` ṗ and differenced velocity, the encoder step Δ is
divided by the period twice: per joint the measured q errs by at most
:math:`e_q = \Delta/2 + 3\sigma_q`, the differenced q̇ by :math:`e_v = 2e_q/h_d + 3\sigma_{\dot q}`
and the differenced momentum rate, hence the residual τ_raw, by up to

.. math:: N = 2\sqrt{n_v}\,\|M(q_0)\|_2\, e_v / h .

Explicit Euler of :math:`\dot s = -\Phi_2(s)` stops contracting beyond the radius
:math:`r^*` of :func:`~arbitrary_time.functions.euler_stability_radius` (1.4e3 at
h = 1e-4 s for the paper's T_o2 = 1, ρ_o2 = 1/3): once a noise burst pushes ‖s_o‖ past it, each
step overshoots further and the run diverges within a few steps (paper-notes §16). When
N > r* the run is refused with a message naming what handles it. The bound is that of the
plain difference for every velocity taken from the encoder: the filtered chains
(``lowpass``, ``levant``, ``kalman``) and the exact Φ step were measured to diverge as well at
h = 1e-4 s with a 20-bit encoder (within 11 ms), since the adaptation (12)
and the controller amplify the same noise; the Levant ṗ sources are not checked (measured to
hold, docs/results/real_arm.md). A velocity the drive measures (``velocity = "measured"``,
with or without ``noise_dq``) is not checked: nothing is differenced from the encoder.
"""

from __future__ import annotations

import math

import numpy as np

from .exceptions import ConfigError
from .functions import euler_stability_radius
from .model import RobotModel
from .sensors import SensorParams

RAW_RATE_SOURCES = ("backward_difference",)


def residual_noise_bound(sensor: SensorParams, model: RobotModel, q0: np.ndarray,
                         h: float, drive_period: float) -> float:
    """N [N m]: the worst-case residual error of a velocity differenced from the encoder."""
    e_q = 0.5 * sensor.quantum + 3.0 * sensor.noise_q
    e_v = 2.0 * e_q / drive_period + 3.0 * sensor.noise_dq
    m_norm = float(np.linalg.norm(model.terms(q0, np.zeros(model.nv)).M, 2))
    return 2.0 * math.sqrt(model.nv) * m_norm * e_v / h


def check_observer_sensing(observer, sensor: SensorParams, model: RobotModel,
                           q0: np.ndarray, h: float, drive_period: float) -> None:
    """Raise ConfigError when the residual noise bound exceeds Φ2's explicit-Euler radius."""
    prm = getattr(observer, "params", None)
    if observer.name != "arbitrary_time" or prm is None or sensor.velocity == "measured" \
            or prm.rate_source not in RAW_RATE_SOURCES:
        return
    bound = residual_noise_bound(sensor, model, q0, h, drive_period)
    radius = euler_stability_radius(h, prm.T_o2, prm.rho_o2)
    if bound > radius:
        raise ConfigError(
            f"the sensor's quantization and noise reach the observer's residual as up to "
            f"{bound:.3g} N m (velocity {sensor.velocity!r} from the encoder with rate_source "
            f"'backward_difference' divides the encoder step by the period twice), beyond the "
            f"{radius:.3g} N m where the explicit step of Phi_2 stops contracting: the run "
            f"would diverge within a few steps. Use [sensor] preset = \"drive_1khz\" (or "
            f"\"drive_500hz\"), or observer_params.rate_source = \"levant_filtering\"",
            "sensor")
