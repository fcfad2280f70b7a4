"""Observer interface: a discrete-time block that estimates the external joint torque."""

from __future__ import annotations

import abc
from typing import Any, ClassVar, Mapping

import numpy as np

from ..block import PeriodicBlock
from ..model import DynamicsTerms, RobotModel
from ..parameters import Params
from ..signals import Signals, SignalSpec


class Observer(PeriodicBlock, abc.ABC):
    r"""Estimates :math:`\hat\tau_{ext}` once per control period h from measured q, q̇ and the torque
    applied over the previous period.

    Usable outside the simulator, on a real robot::

        obs = make_observer("arbitrary_time", robot, control_period=1e-3)
        obs.reset(q, dq)
        while True:
            q, dq = read_sensors()
            tau_ext_hat = obs.update(q, dq, tau_applied_last_period)

    Attributes:
        signals: the block's whole state and diagnostics in one buffer (see Signals).
        tau_ext_hat: the current estimate, shape (nv,) [N m] (a view into ``signals``).
        saturated: ``saturated[0] = 1.0`` tells the observer that ``tau_prev`` of the next
            update was clipped at the actuator limits (read by the anti-windup option; a view
            into ``signals``, so a compiled step reads it from the block's own buffer).
    """

    reads_true_torque: ClassVar[bool] = False
    #: names of the compiled step's buffer rows and constants (see :mod:`arbitrary_time.layout`)
    LAYOUT: ClassVar[tuple[str, ...]] = ()
    CONSTANTS: ClassVar[tuple[str, ...]] = ()

    def __init__(self, model: RobotModel, control_period: float,
                 params: Params | Mapping[str, Any] | None = None) -> None:
        super().__init__(model, control_period, params)
        self.signals = Signals([("tau_ext_hat", self.nv, True, "output"), *self.signal_spec(),
                                ("saturated", 1, False)])
        self.tau_ext_hat = self.signals["tau_ext_hat"]
        self.saturated = self.signals["saturated"]

    def signal_spec(self) -> list[SignalSpec]:
        """Extra (name, size, recorded, kind) signals of this observer."""
        return []

    def reset(self, q: np.ndarray, dq: np.ndarray, terms: DynamicsTerms | None = None) -> None:
        """Start from the measured state (q, q̇) with a zero estimate (and no saturation)."""
        self.signals.clear()
        self._reset(q, dq, terms if terms is not None else self.model.terms(q, dq))

    @abc.abstractmethod
    def _reset(self, q: np.ndarray, dq: np.ndarray, terms: DynamicsTerms) -> None:
        """Initialize the block's state (signals are zero on entry)."""

    def update(self, q: np.ndarray, dq: np.ndarray, tau_prev: np.ndarray,
               terms: DynamicsTerms | None = None,
               tau_ext: np.ndarray | None = None) -> np.ndarray:
        r"""Advance one control period and return the estimate.

        Args:
            q: measured configuration, shape (nq,).
            dq: measured joint velocity, shape (nv,) [rad/s].
            tau_prev: torque applied over the period that just ended, shape (nv,) [N m].
            terms: M, C, G at (q, dq); computed from the model when omitted.
            tau_ext: the true external torque; read only by the ``oracle`` ablation.

        Returns:
            :math:`\hat\tau_{ext}`, shape (nv,) [N m] (the block's own buffer: copy to keep).
        """
        if terms is None:
            terms = self.model.terms(q, dq)
        self.step(q, dq, tau_prev, terms.M, terms.C, terms.G, tau_ext)
        return self.tau_ext_hat

    @abc.abstractmethod
    def step(self, q: np.ndarray, dq: np.ndarray, tau_prev: np.ndarray, M: np.ndarray,
             C: np.ndarray, G: np.ndarray, tau_ext: np.ndarray | None) -> None:
        """:meth:`update` without checks, M, C, G given (the simulator's hot path)."""

    @abc.abstractmethod
    def reference_step(self, q: np.ndarray, dq: np.ndarray, tau_prev: np.ndarray,
                       M: np.ndarray, C: np.ndarray, G: np.ndarray,
                       tau_ext: np.ndarray | None) -> None:
        """:meth:`step` in plain numpy, written as the paper writes the equations.

        The compiled step is held to it at 1e-12 (``tests/test_twins.py``); a new law may ship
        with this method first and its compiled step later.
        """
