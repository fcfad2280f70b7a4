r"""Joint velocities and accelerations from sampled positions: zero-phase low-pass, then
central differences.

A Butterworth low-pass of order n and cut-off f_c is run forward and backward
(``scipy.signal.sosfiltfilt``): zero phase, magnitude :math:`1/(1 + (f/f_c)^{2n})` (order 2n).
Then :math:`\dot q` and :math:`\ddot q` are second-order central differences of the filtered
q (``numpy.gradient``). The torque is filtered by the same filter, so both sides of
:math:`\tau = Y\theta - \tau_f` see the same frequency response (Khalil & Dombre §12.5.2
"parallel filtering"). A recorded :math:`\dot q` (if given) is filtered and differentiated once
instead of differentiating q twice.

The Coulomb term :math:`f_c\tanh(\dot q/v_s)` changes sign within milliseconds at a velocity
reversal, so :math:`\ddot q` jumps there; the filtered :math:`\ddot q` spreads that jump over
the filter's response, and so must the regressor: its Coulomb column is the *filtered*
:math:`\tanh(\dot q_{raw}/v_s)` (raw: the recorded q̇, else the central difference of the raw
q), not the tanh of the filtered velocity. Where a joint's velocity reverses, the arm may
stick (stiction; a stiff tanh the plant integrates only approximately), which no smooth model
fits: the rows of that joint within ``reversal_window`` of a reversal, or while it moves slower
than LOW_SPEED_FACTOR v_s (creeping against Coulomb friction), are left out of the fit
(:attr:`Smoothed.usable`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigError

DEFAULT_CUTOFF = 10.0  # [Hz]
DEFAULT_ORDER = 4
EDGE_PERIODS = 4.0  # cut-off periods dropped at each end (filter transients)
PAD_PERIODS = 10.0  # cut-off periods of odd extension before filtering
REVERSAL_WINDOW = 0.1  # [s] rows left out on each side of a joint's velocity reversal
LOW_SPEED_FACTOR = 20.0  # rows of a joint slower than this many v_s are left out (creep)


@dataclass(frozen=True)
class FilterSettings:
    """The low-pass: cut-off [Hz] and order; ``edge`` seconds trimmed at each end."""

    cutoff: float = DEFAULT_CUTOFF
    order: int = DEFAULT_ORDER
    reversal_window: float = REVERSAL_WINDOW

    @property
    def edge(self) -> float:
        """Seconds dropped at both ends, EDGE_PERIODS / f_c [s]."""
        return EDGE_PERIODS / self.cutoff

    def to_dict(self) -> dict[str, object]:
        """As recorded in identification.json."""
        return {"kind": "butterworth, zero-phase (sosfiltfilt)", "cutoff_hz": self.cutoff,
                "order": self.order, "derivatives": "central differences (numpy.gradient)",
                "edge_trimmed_s": self.edge,
                "rows_left_out_at_velocity_reversals_s": self.reversal_window}


@dataclass(frozen=True)
class Smoothed:
    """Filtered signals on the kept samples: t (N,), q (N, nv), dq, ddq, tau [SI] and the
    filtered Coulomb shape tanh(q̇_raw / v_s) (N, nv).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    coulomb: np.ndarray
    usable: np.ndarray  # (N, nv) bool: joint i's row at sample k is fitted


def low_pass(x: np.ndarray, fs: float, settings: FilterSettings) -> np.ndarray:
    """x (N, k) filtered along axis 0 at sampling rate fs [Hz]."""
    import scipy.signal

    if not 0 < settings.cutoff < 0.5 * fs:
        raise ConfigError(f"the filter cut-off {settings.cutoff:g} Hz must be below half the "
                          f"sampling rate ({0.5 * fs:g} Hz)", "cutoff")
    sos = scipy.signal.butter(settings.order, settings.cutoff, fs=fs, output="sos")
    # odd extension over PAD_PERIODS cut-off periods (scipy's default, 3 (2 n_sections + 1)
    # samples, leaves transients of ~1/f_c at both ends)
    pad = min(x.shape[0] - 1, int(PAD_PERIODS * fs / settings.cutoff))
    return scipy.signal.sosfiltfilt(sos, x, axis=0, padlen=pad)


def smooth(t: np.ndarray, q: np.ndarray, dq: np.ndarray | None, tau: np.ndarray,
           settings: FilterSettings, coulomb_velocity: float) -> Smoothed:
    """Filtered q, q̇, q̈ and τ on uniformly sampled t, the filter's edges trimmed."""
    dt = float(np.median(np.diff(t)))
    fs = 1.0 / dt
    qf = low_pass(q, fs, settings)
    if dq is None:
        dqf = np.gradient(qf, dt, axis=0)
    else:
        dqf = low_pass(dq, fs, settings)
    ddqf = np.gradient(dqf, dt, axis=0)
    tauf = low_pass(tau, fs, settings)
    raw = dq if dq is not None else np.gradient(q, dt, axis=0)
    coulomb = low_pass(np.tanh(raw / coulomb_velocity), fs, settings)
    usable = _away_from_reversals(t, dqf, settings.reversal_window) & \
        (np.abs(raw) > LOW_SPEED_FACTOR * coulomb_velocity)
    keep = (t >= t[0] + settings.edge) & (t <= t[-1] - settings.edge)
    return Smoothed(t[keep], qf[keep], dqf[keep], ddqf[keep], tauf[keep], coulomb[keep],
                    usable[keep])


def _away_from_reversals(t: np.ndarray, dq: np.ndarray, window: float) -> np.ndarray:
    """(N, nv) True where joint i's velocity does not change sign within ``window`` [s]."""
    usable = np.ones(dq.shape, dtype=bool)
    for i in range(dq.shape[1]):
        flips = t[1:][np.sign(dq[1:, i]) != np.sign(dq[:-1, i])]
        if flips.size:
            nearest = np.searchsorted(flips, t)
            before = np.abs(t - flips[np.maximum(nearest - 1, 0)])
            after = np.abs(flips[np.minimum(nearest, flips.size - 1)] - t)
            usable[:, i] = np.minimum(before, after) > window
    return usable
