"""Tracking controllers and the admittance models, registered by name."""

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
from .task_admittance import TaskAdmittanceParams, TaskSpaceAdmittance

CONTROLLERS: dict[str, type[Controller]] = {
    c.name: c for c in (ArbitraryTimeSMC, PredefinedTimeSMC, ComputedTorquePD)
}


ADMITTANCE_MODELS: dict[str, type[AdmittanceModel] | type[TaskSpaceAdmittance]] = {
    c.name: c for c in (AdmittanceModel, TaskSpaceAdmittance)}


def make_admittance(name: str, model: RobotModel, control_period: float,
                    params: Mapping[str, Any] | None = None, enabled: bool = True,
                    frame: str = "") -> AdmittanceModel | TaskSpaceAdmittance:
    """Build a registered admittance model ("joint": Eq. 2, the default; "task": task space)."""
    cls = lookup(ADMITTANCE_MODELS, name, "admittance model")
    if cls is TaskSpaceAdmittance:
        return cls(model, control_period, params, enabled=enabled, frame=frame)
    return cls(model, control_period, params, enabled=enabled)


def make_controller(name: str, model: RobotModel, control_period: float,
                    params: Mapping[str, Any] | None = None) -> Controller:
    """Build a registered controller; unknown names list the registered ones."""
    return lookup(CONTROLLERS, name, "controller")(model, control_period, params)


__all__ = ["ADMITTANCE_MODELS", "CONTROLLERS", "AdmittanceModel", "AdmittanceParams",
           "ArbitraryTimeSMC", "ArbitraryTimeSMCParams", "ComputedTorquePD",
           "ComputedTorquePDParams", "Controller", "PredefinedTimeSMC", "PredefinedTimeSMCParams",
           "TaskAdmittanceParams", "TaskSpaceAdmittance", "make_admittance", "make_controller"]
