"""Named layouts of the packed buffers that compiled kernels read.

A block keeps its signals in one float64 buffer (see :class:`~arbitrary_time.signals.Signals`)
and its constants in one float64 vector: numba's call cost grows with the number of array
arguments, so a kernel takes ``(data, bounds, consts)`` instead of one array per signal. The
block declares the order once, as a tuple of names, next to integer constants of the same
names in upper case::

    LAYOUT = ("xi", "tau_ext_hat", "s_o")
    XI, TAU_EXT_HAT, S_O = range(3)
    CONSTANTS = ("T_o1", "rho_o1", "h")
    T_O1, RHO_O1, H = range(3)

and the kernel reads ``view(data, b, XI)`` and ``c[T_O1]``. ``tests/test_twins.py`` checks that
every registered block's constants match its tuples, so a swap cannot go unnoticed.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from numba import njit

from .parameters import Params


@njit(inline="always")
def view(data: np.ndarray, bounds: np.ndarray, row: int) -> np.ndarray:
    """The signal of layout row ``row``: ``data[bounds[row, 0]:bounds[row, 1]]``."""
    return data[bounds[row, 0]:bounds[row, 1]]


def pack_constants(names: Sequence[str], params: Params | None = None,
                   **derived: float) -> np.ndarray:
    """The constants vector of a kernel, in the order of ``names``.

    Each name is a field of ``params`` or a keyword in ``derived`` (values the block computes,
    such as the control period ``h`` or a filter coefficient).

    Raises:
        KeyError: a name that is neither (a layout written out of step with its block).
    """
    values: list[float] = []
    for name in names:
        if name in derived:
            values.append(float(derived[name]))
        elif params is not None and hasattr(params, name):
            values.append(float(getattr(params, name)))
        else:
            raise KeyError(f"constant {name!r} is neither a parameter nor given")
    unused = set(derived) - set(names)
    if unused:
        raise KeyError(f"derived constant(s) {sorted(unused)} are not in the layout")
    return np.array(values, dtype=float)


def check_constants(names: Sequence[str], namespace: dict[str, Any]) -> list[str]:
    """Mismatches between a layout tuple and the upper-case index constants of ``namespace``."""
    problems = []
    for i, name in enumerate(names):
        key = name.upper()
        if namespace.get(key) != i:
            problems.append(f"{key} = {namespace.get(key)!r}, expected {i} ({name!r})")
    return problems
