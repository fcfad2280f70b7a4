"""Signals: one flat float64 buffer per block, with named views.

Keeping a block's whole state in one contiguous array makes the simulator's per-step
divergence check and its recording a single array operation per block. Each signal declares
what it is: an ``output`` (read by other blocks), ``state`` (carried from step to step),
``scratch`` (recomputed every step) or a ``constant`` (set once at construction, e.g. a gain
vector). Constants are laid out after everything else, so :attr:`Signals.checked` (what the
divergence check scans) and :meth:`Signals.clear` (what a reset zeroes) leave them alone.
"""

from __future__ import annotations

from typing import Sequence, Union

import numpy as np

KINDS = ("output", "state", "scratch", "constant")
#: (name, size, recorded) or (name, size, recorded, kind); the kind defaults to "state"
SignalSpec = Union[tuple[str, int, bool], tuple[str, int, bool, str]]


class Signals:
    """Named, contiguous float64 views into one buffer.

    Args:
        spec: (name, size, recorded[, kind]) entries; ``recorded`` marks diagnostics worth
            saving, ``kind`` is one of :data:`KINDS` (default ``"state"``).

    Attributes:
        checked: the non-constant part of the buffer (a view).
        kinds: the kind of each signal, by name.
    """

    def __init__(self, spec: Sequence[SignalSpec]) -> None:
        entries = [(e[0], e[1], e[2], e[3] if len(e) > 3 else "state") for e in spec]
        for name, _, _, kind in entries:
            if kind not in KINDS:
                raise ValueError(f"signal {name!r}: kind {kind!r} is not one of {KINDS}")
        total = sum(size for _, size, _, _ in entries)
        self.data = np.zeros(total)
        self.slices: dict[str, slice] = {}
        self.kinds: dict[str, str] = {}
        self.recorded: list[str] = []
        start = 0
        # constants last: the checked, cleared part is one prefix of the buffer
        for name, size, recorded, kind in sorted(entries, key=lambda e: e[3] == "constant"):
            if name in self.slices:
                raise ValueError(f"duplicate signal {name!r}")
            self.slices[name] = slice(start, start + size)
            self.kinds[name] = kind
            start += size
        self.recorded = [name for name, _, recorded, _ in entries if recorded]
        n_constant = sum(size for _, size, _, kind in entries if kind == "constant")
        self.checked = self.data[:total - n_constant]

    def clear(self) -> None:
        """Zero every signal but the constants."""
        self.checked[:] = 0.0

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[self.slices[name]]

    def bounds(self, names: Sequence[str]) -> np.ndarray:
        """(start, stop) of each named signal, shape (len(names), 2), for compiled kernels.

        A kernel takes ``data`` and these bounds instead of one view per signal: numba's call
        overhead grows with the number of array arguments.
        """
        return np.array([(self.slices[n].start, self.slices[n].stop) for n in names],
                        dtype=np.int64)

    def locate(self, flat_index: int) -> tuple[str, int]:
        """(signal name, element) of an index into ``data``."""
        for name, s in self.slices.items():
            if s.start <= flat_index < s.stop:
                return name, flat_index - s.start
        raise IndexError(flat_index)

    def recorded_columns(self) -> np.ndarray:
        """Indices into ``data`` of the recorded signals, in order (for np.take)."""
        if not self.recorded:
            return np.zeros(0, dtype=np.int64)
        return np.concatenate([np.arange(self.slices[n].start, self.slices[n].stop)
                               for n in self.recorded]).astype(np.int64)

    def split(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        """Recorded signals of a (samples, recorded columns) array of snapshots."""
        out, start = {}, 0
        for name in self.recorded:
            size = self.slices[name].stop - self.slices[name].start
            out[name] = np.ascontiguousarray(rows[:, start:start + size])
            start += size
        return out
