r"""The scalar tracking test of Fig. 5 (a, b) (paper-notes §10).

A first-order plant :math:`\dot x = u` tracks :math:`x_d = 0.5 \sin(0.4 t)` from
:math:`x(0) = 1` with :math:`u = \dot x_d - F(e)`, :math:`e = x - x_d`, so that
:math:`\dot e = -F(e)`. Two error laws are compared:

* ours, :math:`F(e) = e^{|e|^\rho} |e|^{1-\rho} \mathrm{sign}(e) / (T_c \rho)` with
  :math:`T_c = 0.5` s, :math:`\rho = 1/7`;
* [13], :math:`F(e) = \frac{\pi}{\eta T_c}(\mathrm{sig}(e)^{1-\eta/2} + \mathrm{sig}(e)^{1+\eta/2})`
  with :math:`T_c = 0.5` s, :math:`\eta = 1/2`.

The plant is integrated with explicit Euler at the robot runs' step h = 1e-4 s.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, overload

import numpy as np

from ..functions import f_scalar, predefined_phi, settling_time_bound

T_C = 0.5  # [s]
RHO = 1 / 7
ETA = 1 / 2
X0 = 1.0  # assumed (paper-notes §10); x is dimensionless
AMPLITUDE = 0.5
OMEGA = 0.4  # [rad/s]
STEP = 1e-4  # [s]
RECORD_EVERY = 10  # samples every 1 ms


@dataclasses.dataclass(frozen=True)
class ScalarRun:
    """One closed loop of the scalar test.

    Attributes:
        label: legend text.
        t: sample times [s].
        e: tracking error x - x_d.
        u: control input.
        bound_s: the law's designed settling-time bound for e(0) [s].
    """

    label: str
    t: np.ndarray
    e: np.ndarray
    u: np.ndarray
    bound_s: float


@overload
def desired(t: float) -> tuple[float, float]: ...
@overload
def desired(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
def desired(t: np.ndarray | float) -> tuple[np.ndarray | float, np.ndarray | float]:
    """x_d(t) and its derivative (floats for a float t, arrays for an array)."""
    return AMPLITUDE * np.sin(OMEGA * t), AMPLITUDE * OMEGA * np.cos(OMEGA * t)


def initial_error() -> float:
    """|e(0)| = |x(0) − x_d(0)|."""
    return abs(X0 - float(desired(0.0)[0]))


def ours(e: float) -> float:
    """The paper's arbitrary-time error law F(e) (T_c = 0.5 s, ρ = 1/7)."""
    return f_scalar(e, T_C, RHO)


def predefined(e: float) -> float:
    """The predefined-time error law of [13] (T_c = 0.5 s, η = 1/2)."""
    return float(predefined_phi(np.array([e]), T_C, ETA)[0])


def simulate_scalar(law: Callable[[float], float],
                    duration: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate ẋ = ẋ_d − F(e) from x(0) = X0 and return (t, e, u) sampled every 1 ms."""
    n = int(round(duration / STEP))
    t = np.arange(n) * STEP
    xd, dxd = desired(t)
    e = np.empty(n)
    u = np.empty(n)
    x = X0
    for k in range(n):
        e[k] = x - xd[k]
        u[k] = dxd[k] - law(e[k])
        x += STEP * u[k]
    keep = slice(None, None, RECORD_EVERY)
    return t[keep], e[keep], u[keep]


def run_scalar_test(duration: float) -> dict[str, ScalarRun]:
    """Both closed loops of Fig. 5 (a, b), keyed ``"ours"`` and ``"predefined"``."""
    e0 = initial_error()
    laws = {
        "ours": (ours, f"ours: $T_c$ = {T_C:g} s, ρ = 1/{round(1 / RHO)}",
                 settling_time_bound(e0, T_C, RHO)),
        "predefined": (predefined, f"[13]: $T_c$ = {T_C:g} s, η = 1/{round(1 / ETA)}", T_C),
    }
    return {key: ScalarRun(label, *simulate_scalar(law, duration), bound_s=bound)
            for key, (law, label, bound) in laws.items()}


EFFORT_E0 = (0.01, 0.1, 0.5, 1.0)  # e(0) at which Fig. 5(b)'s effort ratio is shown


def effort_ratio(e0: float) -> float:
    """|u(0)| of ours over [13]'s for an initial error e0: u(0) = ẋ_d(0) − F(e0)."""
    dxd = float(desired(0.0)[1])
    return abs(dxd - ours(e0)) / abs(dxd - predefined(e0))


def parameters() -> dict[str, float]:
    """The scalar test's settings, for the report."""
    return {"T_c": T_C, "rho": RHO, "eta": ETA, "x0": X0, "xd_amplitude": AMPLITUDE,
            "xd_omega": OMEGA, "h": STEP, "e0": initial_error()}
