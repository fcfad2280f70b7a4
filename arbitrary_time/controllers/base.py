"""Controller interface: a discrete-time tracking law run once per control period."""

from __future__ import annotations

import abc
from typing import Any, ClassVar

import numpy as np
from numba import njit

from ..block import ParamsInput, PeriodicBlock
from ..layout import pack_constants
from ..lazy_import import pin
from ..model import DynamicsTerms, RobotModel
from ..signals import Signals, SignalSpec


@njit(cache=True)
def tracking_errors(q, dq, q_r, dq_r, e1, e2, e1_given) -> None:
    """e2 = q̇ - q̇_r, and e1 = q - q_r unless ``e1_given`` (q ⊖ q_r computed by Pinocchio)."""
    for i in range(dq.shape[0]):
        if not e1_given:
            e1[i] = q[i] - q_r[i]
        e2[i] = dq[i] - dq_r[i]


@njit(cache=True)
def inverse_dynamics_law(M, C, G, dq, acc, tau_ext_hat, tau) -> None:
    r"""Eq. (15)'s structure: :math:`\tau = C\dot q + G - \hat\tau_{ext} + M a` [N m]."""
    n = dq.shape[0]
    for i in range(n):
        s = G[i] - tau_ext_hat[i]
        for j in range(n):
            s += C[i, j] * dq[j] + M[i, j] * acc[j]
        tau[i] = s


#: buffer rows every law shares, first in its layout
BASE_LAYOUT = ("tau", "e1", "e2", "acc")
TAU, E1, E2, ACC = range(4)


def reference_errors(model, q, dq, q_r, dq_r) -> tuple[np.ndarray, np.ndarray]:
    """e1 = q ⊖ q_r (plain difference on vector spaces) and e2 = q̇ − q̇_r, in numpy."""
    e1 = q - q_r if model.is_vector_space else pin.difference(model.model, q_r, q)
    return e1, dq - dq_r


def reference_torque(M, C, G, dq, acc, tau_ext_hat) -> np.ndarray:
    """Eq. (15)'s structure in numpy: τ = C q̇ + G − τ̂ext + M a [N m]."""
    return C @ dq + G - tau_ext_hat + M @ acc


class Controller(PeriodicBlock, abc.ABC):
    r"""Tracks the (reshaped) reference :math:`q_r, \dot q_r, \ddot q_r`.

    A law declares its compiled step (:attr:`kernel`), its buffer rows after
    :data:`BASE_LAYOUT` (``LAYOUT``, with the signals of :meth:`signal_spec`), the names of its
    constants (``CONSTANTS``: its parameters' field names, or keys of
    :meth:`derived_constants`), and a plain-numpy :meth:`reference_step`. Forgetting the
    kernel or the twin fails at construction (abstract members).

    Attributes:
        signals: the block's state and diagnostics in one buffer; ``tau`` is the output.
    """

    LAYOUT: ClassVar[tuple[str, ...]] = BASE_LAYOUT
    CONSTANTS: ClassVar[tuple[str, ...]] = ()

    def __init__(self, model: RobotModel, control_period: float,
                 params: ParamsInput = None) -> None:
        super().__init__(model, control_period, params)
        n = self.nv
        self.signals = Signals([("tau", n, True, "output"), ("e1", n, True, "scratch"),
                                ("e2", n, False, "scratch"), ("acc", n, False, "scratch"),
                                *self.signal_spec()])
        self.tau = self.signals["tau"]
        self._e1 = self.signals["e1"]
        self._e1_given = not model.is_vector_space
        self._bounds = self.signals.bounds(self.LAYOUT)
        self._consts = pack_constants(self.CONSTANTS, self.params, **self.derived_constants())
        self._kernel = self.kernel
        self.reset()

    @property
    @abc.abstractmethod
    def kernel(self) -> Any:
        """The compiled step, ``kernel(q, dq, q_r, dq_r, ddq_r, tau_ext_hat, M, C, G, data,
        bounds, consts, e1_given)``: errors, commanded acceleration and Eq. (15)'s torque
        (declare it as ``kernel = staticmethod(_my_step)``).
        """

    def signal_spec(self) -> list[SignalSpec]:
        """Extra (name, size, recorded, kind) signals of this law."""
        return []

    def derived_constants(self) -> dict[str, float]:
        """Constants of ``CONSTANTS`` that are not parameter fields (default: none)."""
        return {}

    def reset(self) -> None:
        """Clear the law's state (its constants stay)."""
        self.signals.clear()

    def update(self, q: np.ndarray, dq: np.ndarray, q_r: np.ndarray, dq_r: np.ndarray,
               ddq_r: np.ndarray, tau_ext_hat: np.ndarray,
               terms: DynamicsTerms | None = None) -> np.ndarray:
        """Torque for this control period, shape (nv,) [N m] (the block's own buffer).

        Args:
            q: measured configuration (nq,).
            dq: measured velocity (nv,) [rad/s].
            q_r: reference configuration (nq,).
            dq_r: reference velocity (nv,) [rad/s].
            ddq_r: reference acceleration (nv,) [rad/s²].
            tau_ext_hat: estimated external torque (nv,) [N m], compensated by the law.
            terms: M, C, G at (q, dq); computed when omitted.
        """
        if terms is None:
            terms = self.model.terms(q, dq)
        self.step(q, dq, q_r, dq_r, ddq_r, tau_ext_hat, terms.M, terms.C, terms.G)
        return self.tau

    def step(self, q: np.ndarray, dq: np.ndarray, q_r: np.ndarray, dq_r: np.ndarray,
             ddq_r: np.ndarray, tau_ext_hat: np.ndarray, M: np.ndarray, C: np.ndarray,
             G: np.ndarray) -> None:
        """:meth:`update` without checks, M, C, G given (the simulator's hot path)."""
        given = self._e1_given
        if given:
            self._e1[:] = pin.difference(self.model.model, q_r, q)
        self._kernel(q, dq, q_r, dq_r, ddq_r, tau_ext_hat, M, C, G, self.signals.data,
                     self._bounds, self._consts, given)

    @abc.abstractmethod
    def reference_step(self, q: np.ndarray, dq: np.ndarray, q_r: np.ndarray, dq_r: np.ndarray,
                       ddq_r: np.ndarray, tau_ext_hat: np.ndarray, M: np.ndarray,
                       C: np.ndarray, G: np.ndarray) -> None:
        """:meth:`step` in plain numpy, written as the paper writes the law (its twin)."""
