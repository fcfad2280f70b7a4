"""arbitrary-time: sensorless interaction control with arbitrary convergence time.

The force observer, admittance model and sliding-mode controller of Yang, Hua and Li (IEEE
TCAS-II 69(4), 2022) on Pinocchio dynamics, for any URDF arm. A guided tour:

* ``simulate(SimulationConfig(...))`` runs one closed loop and returns a ``SimulationResult``
  (named arrays + metadata; ``result.save(folder)``). ``config.SimulationConfig`` lists every
  setting; ``atc-sim run --help`` shows the same ones as flags.
* ``load_robot(name_or_urdf)`` gives a ``RobotModel``; ``robot.terms(q, dq)`` returns M, C, G and
  the momentum p of Eq. (1).
* The blocks, each registered by name, parameterized by a frozen ``Params`` class and usable
  on their own (``update``) or in the simulator (``step``):
  ``observers`` (``OBSERVERS``: the paper's Eqs. 5-14, the classical momentum observer),
  ``controllers`` (``CONTROLLERS``: Eq. 15, the predefined-time SMC of Fig. 5, computed-torque
  PD; ``AdmittanceModel`` for Eq. 2), ``environments`` (``ENVIRONMENTS``: the true external
  torque) and ``references`` (desired trajectories).
* ``functions`` holds the stabilizing functions (Φ, Φe1, Lemma 1's bound); ``metrics`` the
  settling-time measurements; ``paper`` the reproduction of Section IV (``atc-sim paper``).
* Every error is an ``ArbitraryTimeError`` (``exceptions``).

How the code reads the paper, gap by gap: ``docs/paper-notes.md`` in the source repository
(cited as ``paper-notes §N``).
"""

from __future__ import annotations

__version__ = "0.1.0"

from typing import TYPE_CHECKING, Any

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

if TYPE_CHECKING:
    from .config import SimulationConfig, load_config_file
    from .model import DynamicsTerms, RobotModel, load_robot
    from .results import SimulationResult, load_result
    from .simulation import simulate
    from .user_functions import reference_function, torque_function

_LAZY = {"SimulationConfig": "config", "load_config_file": "config",
         "DynamicsTerms": "model", "RobotModel": "model", "load_robot": "model",
         "SimulationResult": "results", "load_result": "results", "simulate": "simulation",
         "reference_function": "user_functions", "torque_function": "user_functions"}
"""Public names imported on first use (``import arbitrary_time`` stays cheap, so does the CLI)."""


def __getattr__(name: str) -> Any:
    """PEP 562: import the module of a public name the first time it is read."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__all__ = [
    "__version__",
    "ArbitraryTimeError", "ConfigError", "CorruptResultError", "ModelLoadError",
    "ParameterError", "ResultIOError", "SimulationDiverged", "SimulationError",
    "SimulationInterrupted", "URDFValidationError",
    "DynamicsTerms", "RobotModel", "load_robot",
    "SimulationConfig", "load_config_file", "SimulationResult", "load_result", "simulate",
    "reference_function", "torque_function",
]
