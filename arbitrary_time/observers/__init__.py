"""Force observers, registered by name."""

from __future__ import annotations

from typing import Any, Mapping

from ..block import lookup
from ..model import RobotModel
from .arbitrary_time import ArbitraryTimeObserver, ArbitraryTimeParams
from .base import Observer
from .momentum import MomentumObserver, MomentumParams, NoObserver
from .momentum_rate import RATE_SOURCES, MomentumRateSource
from .true_torque import TrueTorqueObserver

OBSERVERS: dict[str, type[Observer]] = {
    c.name: c for c in (ArbitraryTimeObserver, MomentumObserver, NoObserver, TrueTorqueObserver)
}


def make_observer(name: str, model: RobotModel, control_period: float,
                  params: Mapping[str, Any] | None = None) -> Observer:
    """Build a registered observer; unknown names list the registered ones."""
    return lookup(OBSERVERS, name, "observer")(model, control_period, params)


__all__ = ["OBSERVERS", "RATE_SOURCES", "ArbitraryTimeObserver", "ArbitraryTimeParams",
           "MomentumObserver", "MomentumParams", "MomentumRateSource", "NoObserver",
           "Observer", "TrueTorqueObserver", "make_observer"]
