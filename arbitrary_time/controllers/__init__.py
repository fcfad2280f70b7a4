"""Tracking controllers and the admittance model, registered by name."""

from __future__ import annotations

from typing import Any, Mapping

from ..block import lookup
from ..model import RobotModel
from .admittance import AdmittanceModel, AdmittanceParams
from .arbitrary_time_smc import ArbitraryTimeSMC, ArbitraryTimeSMCParams
from .base import Controller
from .baselines import (
    ComputedTorquePD,
    ComputedTorquePDParams,
    PredefinedTimeSMC,
    PredefinedTimeSMCParams,
)

CONTROLLERS: dict[str, type[Controller]] = {
    c.name: c for c in (ArbitraryTimeSMC, PredefinedTimeSMC, ComputedTorquePD)
}


def make_controller(name: str, model: RobotModel, control_period: float,
                    params: Mapping[str, Any] | None = None) -> Controller:
    """Build a registered controller; unknown names list the registered ones."""
    return lookup(CONTROLLERS, name, "controller")(model, control_period, params)


__all__ = ["CONTROLLERS", "AdmittanceModel", "AdmittanceParams", "ArbitraryTimeSMC",
           "ArbitraryTimeSMCParams", "ComputedTorquePD", "ComputedTorquePDParams", "Controller",
           "PredefinedTimeSMC", "PredefinedTimeSMCParams", "make_controller"]
