"""Base of every registered, parameterized part (observers, controllers, environments, ...)."""

from __future__ import annotations

import math
from typing import Any, ClassVar, Mapping, TypeVar

from .exceptions import ConfigError, ParameterError
from .model import RobotModel
from .parameters import Params

ParamsInput = Params | Mapping[str, Any] | None  # validated Params, a plain mapping, or defaults

T = TypeVar("T")


class Block:
    """A part built for one robot from validated, frozen parameters.

    Attributes:
        name: registry key; description: one line for ``atc-sim list``.
        Params: the parameter class (defaults, units, ranges).
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    Params: ClassVar[type[Params]] = Params
    #: an instance of the block's own ``Params`` subclass (typed Any: its fields vary per block)
    params: Any
    #: parameters under which the block shows its behaviour in a 50 ms contract run from the
    #: robot's home posture (e.g. a contact plane inside the tool); merged into every case
    contract_params: ClassVar[Mapping[str, Any]] = {}

    def __init__(self, model: RobotModel, params: ParamsInput = None) -> None:
        self.model = model
        self.nv = model.nv
        self.params = params if isinstance(params, Params) else self.Params.from_mapping(params)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params!r})"

    @classmethod
    def designed_bounds(cls, params: Mapping[str, Any],
                        result: Any) -> dict[str, tuple[float, str]]:
        """The settling-time bounds this block was designed to meet, by recorded quantity.

        Args:
            params: the block's parameters as recorded in a result's metadata.
            result: the run (for bounds that depend on an initial value, e.g. Lemma 1's).

        Returns:
            ``{quantity: (bound [s], how it is obtained)}``; empty for a block without a
            finite-time guarantee.
        """
        return {}


class PeriodicBlock(Block):
    """A discrete-time block run once per control period h [s]."""

    def __init__(self, model: RobotModel, control_period: float,
                 params: ParamsInput = None) -> None:
        if isinstance(control_period, bool) or not isinstance(control_period, (int, float)) \
                or not math.isfinite(control_period) or control_period <= 0:
            raise ParameterError("control_period", control_period, "a finite number > 0 [s]",
                                 self.name)
        self.h = float(control_period)
        super().__init__(model, params)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params!r}, h={self.h})"


def lookup(registry: Mapping[str, T], name: str, kind: str) -> T:
    """``registry[name]``, or a ConfigError that lists the registered names."""
    try:
        return registry[name]
    except KeyError:
        raise ConfigError(f"unknown {kind} {name!r}; choose from {', '.join(registry)}",
                          kind) from None
