r"""ABLATION: the estimate is the true external torque, :math:`\hat\tau_{ext} = \tau_{ext}`.

Not an observer a real arm can run: it reads the simulator's true τ_ext (like the ``oracle``
ṗ source, it is labelled oracle in every output). It separates what the force estimate's
error does to the controller from what the controller does by itself: with it, the
controller's premise "an exact estimate" holds from the first control step on (the estimate
is zero over the first period, like every observer's).
"""

from __future__ import annotations

from ..parameters import Params
from .base import Observer


class TrueTorqueParams(Params):
    """The true-torque ablation has no parameters."""

    owner = "observer.true_torque"


class TrueTorqueObserver(Observer):
    r"""ABLATION: :math:`\hat\tau_{ext} = \tau_{ext}` at each control step (reads the truth)."""

    name = "true_torque"
    description = "ABLATION: the estimate is the true external torque (oracle)"
    Params = TrueTorqueParams
    reads_true_torque = True

    def _reset(self, q, dq, terms) -> None:
        pass

    def step(self, q, dq, tau_prev, M, C, G, tau_ext) -> None:
        if tau_ext is None:
            raise ValueError("the true_torque ablation needs the true external torque")
        self.tau_ext_hat[:] = tau_ext

    def reference_step(self, q, dq, tau_prev, M, C, G, tau_ext) -> None:
        """τ̂_ext = τ_ext."""
        self.step(q, dq, tau_prev, M, C, G, tau_ext)
