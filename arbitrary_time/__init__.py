"""arbitrary-time: sensorless interaction control with arbitrary convergence time."""

from __future__ import annotations

__version__ = "0.1.0"

from .config import SimulationConfig, load_config_file
from .exceptions import (
    ArbitraryTimeError,
    ConfigError,
    CorruptResultError,
    ModelLoadError,
    ParameterError,
    ResultIOError,
    SimulationDiverged,
    SimulationError,
    SimulationInterrupted,
    URDFValidationError,
)
from .model import DynamicsTerms, RobotModel, load_robot
from .results import SimulationResult
from .simulation import Fault, simulate

__all__ = [
    "__version__",
    "ArbitraryTimeError", "ConfigError", "CorruptResultError", "ModelLoadError",
    "ParameterError", "ResultIOError", "SimulationDiverged", "SimulationError",
    "SimulationInterrupted", "URDFValidationError",
    "DynamicsTerms", "RobotModel", "load_robot",
    "SimulationConfig", "load_config_file", "SimulationResult", "Fault", "simulate",
]
