"""Frozen, validated parameter sets: each field states its unit, its range and a one-line doc."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar, Mapping, Self, dataclass_transform

import numpy as np

from .exceptions import ConfigError, ParameterError

_RANGES = {
    "positive": ("> 0", lambda x: x > 0),
    "nonneg": (">= 0", lambda x: x >= 0),
    "open01": ("in (0, 1)", lambda x: 0 < x < 1),
    "open0half": ("in (0, 1/2]", lambda x: 0 < x <= 0.5),
    "any": ("", lambda x: True),
}


def param(default: Any, check: str = "any", unit: str = "", doc: str = "",
          choices: tuple[str, ...] = (), **extra: Any) -> Any:
    """A parameter field: default, range check (see ``_RANGES``), unit and description.

    ``extra`` metadata: ``kind`` ("table": a mapping of sub-parameters; "names": a tuple of
    strings or None; "custom": validated by the owner), and presentation hints read by the
    command line (``flag``, ``metavar``, ``default_text``, ``cli=False``, ``registry``).
    """
    meta = {"check": check, "unit": unit, "doc": doc, "choices": choices, **extra}
    if isinstance(default, Mapping):
        frozen = dict(default)
        return dataclasses.field(default_factory=lambda: dict(frozen), metadata=meta)
    if isinstance(default, (list, tuple)):
        return dataclasses.field(default=tuple(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def table(mapping: Any, where: str) -> dict[str, Any]:
    """A mapping of sub-parameters with '-' in keys read as '_' and lists as tuples."""
    if mapping is None:
        return {}
    if not isinstance(mapping, Mapping):
        raise ConfigError(f"expected a table of parameters, got {mapping!r}", where)
    return {str(k).replace("-", "_"): (tuple(v) if isinstance(v, list) else v)
            for k, v in mapping.items()}


def per_joint(values: tuple, name: str, n: int, owner: str) -> np.ndarray:
    """A per-joint vector from 1 value (broadcast) or n values.

    Raises:
        ParameterError: any other count.
    """
    if len(values) == 1:
        return np.full(n, float(values[0]))
    if len(values) != n:
        raise ParameterError(name, list(values), f"1 or {n} values", owner)
    return np.array(values, dtype=float)


def _check_number(owner: str, name: str, value: Any, check: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(name, value, "a number", owner)
    valid, ok = _RANGES[check]
    if not math.isfinite(value) or not ok(value):
        raise ParameterError(name, value, f"a finite number {valid}".rstrip(), owner)
    return float(value)


def _takes_values(f: dataclasses.Field) -> bool:
    """Whether a field holds a tuple of numbers (its default or its declared type says so)."""
    return isinstance(f.default, tuple) or "tuple" in str(f.type)


@dataclass_transform(frozen_default=True)  # fields: param(default, ...) is their default
@dataclasses.dataclass(frozen=True)
class Params:
    """Base of every parameter set; subclasses declare fields with :func:`param`."""

    owner: ClassVar[str] = "params"

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        dataclasses.dataclass(frozen=True)(cls)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, self._checked(f, getattr(self, f.name)))

    def _checked(self, f: dataclasses.Field, value: Any) -> Any:
        """``value`` of field ``f`` checked against its declaration, in its normal form."""
        meta = f.metadata
        kind = meta.get("kind")
        if kind == "custom":
            return value
        if kind == "table":
            return table(value, f.name)
        if kind == "names":
            if value is None:
                return None
            items = value if isinstance(value, (list, tuple)) else (value,)
            return tuple(str(x) for x in items)
        if meta.get("choices"):
            if value not in meta["choices"]:
                raise ParameterError(f.name, value, f"one of {list(meta['choices'])}",
                                     self.owner)
            return value
        if isinstance(f.default, bool):
            if not isinstance(value, bool):
                raise ParameterError(f.name, value, "true or false", self.owner)
            return value
        if isinstance(value, (list, tuple)) and not _takes_values(f):
            raise ParameterError(f.name, list(value), "one number, not a list", self.owner)
        if isinstance(f.default, tuple) or isinstance(value, (list, tuple)):
            if not isinstance(value, (list, tuple)):
                value = (value,)
            return tuple(_check_number(self.owner, f"{f.name}[{i}]", v, meta["check"])
                         for i, v in enumerate(value))
        if f.default is None and value is None:
            return value
        if isinstance(f.default, str):
            if not isinstance(value, str):
                raise ParameterError(f.name, value, "a string", self.owner)
            return value
        val = _check_number(self.owner, f.name, value, meta.get("check", "any"))
        if isinstance(f.default, int) and not isinstance(f.default, bool):
            if val != int(val):
                raise ParameterError(f.name, value, "a whole number", self.owner)
            return int(val)
        return val

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None) -> Self:
        """Build from a mapping, refusing unknown keys (the message lists the valid ones)."""
        values = dict(values or {})
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise ConfigError(f"unknown parameter(s) {unknown}; valid: {', '.join(names)}",
                              cls.owner)
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (tuples as lists) for JSON/TOML."""
        return {k: list(v) if isinstance(v, tuple) else v
                for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def describe(cls) -> list[tuple[str, Any, str, str]]:
        """(name, default, unit, doc) for every field, for ``atc-sim list --params``."""
        return [(f.name, f.default, f.metadata.get("unit", ""), f.metadata.get("doc", ""))
                for f in dataclasses.fields(cls)]
