"""The samples a fit uses: the recording filtered, differentiated, trimmed and decimated."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import RobotModel
from .filtering import FilterSettings, smooth
from .recording import Recording, configurations

SAMPLES_PER_CUTOFF = 10.0  # automatic decimation keeps about this many samples per 1/f_c


@dataclass(frozen=True)
class Dataset:
    """t (N,) [s], q (N, nq), dq, ddq, tau (N, nv) [SI], the filtered Coulomb shape (N, nv)
    and the decimation applied.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    coulomb: np.ndarray
    usable: np.ndarray
    decimation: int

    @property
    def n_samples(self) -> int:
        """N."""
        return int(self.t.size)


def auto_decimation(sample_rate: float, cutoff: float) -> int:
    """Keep one sample in round(f_s / (SAMPLES_PER_CUTOFF f_c)) (at least 1)."""
    return max(1, int(round(sample_rate / (SAMPLES_PER_CUTOFF * cutoff))))


def prepare(recording: Recording, model: RobotModel, settings: FilterSettings,
            coulomb_velocity: float, decimation: int = 0) -> Dataset:
    """Filter and differentiate the recording, trim the edges, keep one sample in
    ``decimation`` (0: :func:`auto_decimation`).
    """
    sm = smooth(recording.t, recording.theta, recording.dq, recording.tau, settings,
                coulomb_velocity)
    rate = 1.0 / float(np.median(np.diff(recording.t)))
    step = decimation or auto_decimation(rate, settings.cutoff)
    pick = slice(0, None, step)
    return Dataset(sm.t[pick], configurations(model, sm.q[pick]), sm.dq[pick], sm.ddq[pick],
                   sm.tau[pick], sm.coulomb[pick],
                   sm.usable[pick], step)
