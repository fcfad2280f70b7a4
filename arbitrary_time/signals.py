"""Signals: one flat float64 buffer per block, with named views (state, outputs, diagnostics).

Keeping a block's whole state in one contiguous array makes the simulator's per-step
divergence check and its recording a single array operation per block.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np


class Signals:
    """Named, contiguous float64 views into one buffer.

    Args:
        spec: (name, size, recorded) triples; ``recorded`` marks diagnostics worth saving.
    """

    def __init__(self, spec: Sequence[tuple[str, int, bool]]) -> None:
        total = sum(size for _, size, _ in spec)
        self.data = np.zeros(total)
        self.slices: dict[str, slice] = {}
        self.recorded: list[str] = []
        start = 0
        for name, size, recorded in spec:
            if name in self.slices:
                raise ValueError(f"duplicate signal {name!r}")
            self.slices[name] = slice(start, start + size)
            if recorded:
                self.recorded.append(name)
            start += size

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
