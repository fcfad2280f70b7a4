"""Test helpers (not part of the public API).

Block cases drawn from the registries (the contract and twin tests take their cases from
here, so a newly registered block is covered without editing a test) and fault injection
into a running simulation (``Simulator.run(faults=[Fault(...)])``), the special files
(FIFO, ``/dev/zero``, folder, symlink loop, sparse huge file) that every reader must refuse,
and the textbook natural spline that the CSV reference is checked (and benchmarked) against.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .exceptions import ConfigError
from .parameters import Params


def param_variants(params_cls: type[Params]) -> list[dict[str, Any]]:
    """The defaults, then one variant per non-default choice and per flipped switch.

    A ``choices`` field contributes each choice other than its default, a bool field its
    opposite value: every code path a parameter selects is exercised once.
    """
    variants: list[dict[str, Any]] = [{}]
    for f in dataclasses.fields(params_cls):
        choices = f.metadata.get("choices") or ()
        for choice in choices:
            if choice != f.default:
                variants.append({f.name: choice})
        if isinstance(f.default, bool) and not choices:
            variants.append({f.name: not f.default})
    return variants


def block_cases(registry: Mapping[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """(name, params) for every block of a registry and every variant of its parameters."""
    return [(name, variant) for name, cls in registry.items()
            for variant in param_variants(cls.Params)]


def case_id(case: tuple[str, dict[str, Any]]) -> str:
    """A readable pytest id: ``arbitrary_time[rate_source=oracle]``."""
    name, params = case
    if not params:
        return name
    return name + "[" + ",".join(f"{k}={v}" for k, v in params.items()) + "]"


@dataclasses.dataclass(frozen=True)
class Fault:
    """Write ``value`` into ``target[index]`` at the start of control step ``step``.

    ``target`` is one of "q", "dq", "tau", "tau_ext", "observer", "controller", "admittance"
    (the last three: the block's state, outputs and scratch, ``signals.checked``; its constants
    are out of reach). A ``tau_ext`` fault lands after the
    environment's evaluation, the others before the step's measurement.
    """

    step: int
    target: str
    index: int = 0
    value: float = math.nan


class FaultInjector:
    """Applies a run's faults; the simulator calls it only when there are faults."""

    def __init__(self, simulator: Any, faults: Sequence[Fault]) -> None:
        sim = simulator.sim
        targets = {"q": sim["q"], "dq": sim["dq"], "tau": simulator.controller.tau,
                   "tau_ext": sim["tau_ext"], "observer": simulator.observer.signals.checked,
                   "controller": simulator.controller.signals.checked,
                   "admittance": simulator.admittance.signals.checked}
        for fault in faults:
            if fault.target not in targets:
                raise ConfigError(f"unknown fault target {fault.target!r}; choose from "
                                  f"{', '.join(targets)}", "fault")
            if not 0 <= fault.index < targets[fault.target].size:
                raise ConfigError(f"fault index {fault.index} is outside {fault.target}'s "
                                  f"{targets[fault.target].size} non-constant values", "fault")
        self._targets = targets
        self._at = {f.step: f for f in faults}

    def before_environment(self, k: int) -> None:
        """Faults of step k on everything but τ_ext."""
        fault = self._at.get(k)
        if fault is not None and fault.target != "tau_ext":
            self._targets[fault.target][fault.index] = fault.value

    def after_environment(self, k: int) -> None:
        """A τ_ext fault of step k, over the environment's value."""
        fault = self._at.get(k)
        if fault is not None and fault.target == "tau_ext":
            self._targets[fault.target][fault.index] = fault.value


SPECIAL_FILE_KINDS = ("fifo", "dev_zero", "folder", "loop")


def make_special_file(path: Path, kind: str) -> Path:
    """Create ``path`` as a special file of one of :data:`SPECIAL_FILE_KINDS` or ``"huge"``.

    ``"huge"`` is a sparse 1 TiB regular file (it takes no disk); ``"loop"`` a symlink to
    itself.
    """
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "dev_zero":
        path.symlink_to("/dev/zero")
    elif kind == "folder":
        path.mkdir()
    elif kind == "loop":
        path.symlink_to(path.name)
    elif kind == "huge":
        path.write_bytes(b"")
        os.truncate(path, 2**40)
    else:
        raise ValueError(f"unknown special file kind {kind!r}")
    return path


def dense_natural_curvatures(knots: np.ndarray, y: np.ndarray) -> np.ndarray:
    r"""Knot curvatures M of the natural cubic spline through (knots, y), by a dense n × n solve.

    .. math:: h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1}
              = 6 (s_i - s_{i-1}), \quad M_0 = M_{n-1} = 0

    with :math:`h_i` the knot spacings and :math:`s_i` the chord slopes: the textbook form,
    independent of the CSV reference's O(n) solve (and its implementation before it), O(n²)
    memory.
    """
    n, h = len(knots), np.diff(knots)
    A, rhs = np.zeros((n, n)), np.zeros_like(y)
    A[0, 0] = A[-1, -1] = 1.0
    for i in range(1, n - 1):
        A[i, i - 1], A[i, i], A[i, i + 1] = h[i - 1], 2 * (h[i - 1] + h[i]), h[i]
        rhs[i] = 6 * ((y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1])
    return np.linalg.solve(A, rhs)
