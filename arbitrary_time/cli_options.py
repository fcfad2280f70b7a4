"""Command-line flags generated from :class:`~arbitrary_time.config.SimulationConfig`.

Every configuration field becomes one flag, named after the field (``control_period`` →
``--control-period``), typed by its default, with its declared description, unit and default
in the help text. A new field therefore appears on the command line with no further edit:

* a number → ``--name X``; a bool → ``--name`` / ``--no-name``; a string with ``choices`` (or a
  registry) → a choice; a tuple of numbers → ``--name 'X1 X2 ...'``; a ``names`` tuple →
  ``--name A B ...``;
* a ``table`` field (``<block>_params``) → a repeatable ``--<block>-param KEY=VALUE`` (values
  read as TOML), merged into the table of the configuration file;
* field metadata may rename the flag (``flag``), set its ``metavar`` or describe a default
  that is not a value (``default_text``); ``cli=False`` leaves a field to a hand-written flag.

A flag that is not given is absent from the parsed namespace (``argparse.SUPPRESS``), so the
configuration file's value stands.
"""

from __future__ import annotations

import argparse
import dataclasses
import tomllib
from typing import Any, Iterable, Mapping

from .config import SimulationConfig
from .exceptions import ConfigError

TABLE_SUFFIX = "_params"


def key_value(text: str) -> tuple[str, Any]:
    """Parse KEY=VALUE; VALUE is read as TOML (numbers, true/false, [lists], "strings")."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    key, raw = text.split("=", 1)
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key.strip(), value


def numbers(text: str) -> list[float]:
    """Numbers separated by spaces or commas."""
    try:
        return [float(x) for x in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers, got {text!r}") from None


def names_or_numbers(text: str) -> str | list[float]:
    """A keyword (``none``, ``urdf``) or numbers."""
    text = text.strip()
    return text if text.isalpha() else numbers(text)


def flag_of(field: dataclasses.Field) -> str:
    """The flag of a configuration field (``--control-period``, ``--observer-param``)."""
    meta = field.metadata
    if meta.get("flag"):
        return "--" + meta["flag"]
    name = field.name
    if meta.get("kind") == "table":
        name = name[: -len(TABLE_SUFFIX)] + "_param"
    return "--" + name.replace("_", "-")


def _help(field: dataclasses.Field, repeatable: bool = False) -> str:
    meta = field.metadata
    doc = meta.get("doc") or field.name.replace("_", " ")
    unit = f" [{meta['unit']}]" if meta.get("unit") else ""
    if meta.get("kind") == "table":
        return f"{doc} (repeatable)"
    default = meta.get("default_text")
    if default is None:
        value = field.default
        default = " ".join(map(str, value)) if isinstance(value, tuple) else value
    return (f"{doc}{unit} (default {default})").replace("%", "%%")


def _choices(field: dataclasses.Field) -> list[str] | None:
    meta = field.metadata
    if meta.get("choices"):
        return list(meta["choices"])
    if meta.get("registry"):
        from .config import block_registries

        return sorted(block_registries()[meta["registry"]])
    return None


def add_config_flags(parser: argparse.ArgumentParser,
                     only: Iterable[str] | None = None) -> None:
    """Add one flag per :class:`SimulationConfig` field (or per field named in ``only``)."""
    wanted = set(only) if only is not None else None
    for field in dataclasses.fields(SimulationConfig):
        meta = field.metadata
        if wanted is not None and field.name not in wanted:
            continue
        if wanted is None and meta.get("cli") is False:
            continue
        common: dict[str, Any] = {"dest": field.name, "default": argparse.SUPPRESS,
                                  "help": _help(field)}
        if meta.get("metavar"):
            common["metavar"] = meta["metavar"]
        kind, default = meta.get("kind"), field.default
        if kind == "table":
            parser.add_argument(flag_of(field), action="append", type=key_value,
                                **{**common, "metavar": "KEY=VALUE"})
        elif kind == "names":
            parser.add_argument(flag_of(field), nargs="*", **common)
        elif kind == "custom":
            parser.add_argument(flag_of(field), type=names_or_numbers, **common)
        elif isinstance(default, bool):
            parser.add_argument(flag_of(field), action=argparse.BooleanOptionalAction,
                                **common)
        elif isinstance(default, tuple):
            common.setdefault("metavar", "'X1 X2 ...'")
            parser.add_argument(flag_of(field), type=numbers, **common)
        elif isinstance(default, str):
            choices = _choices(field)
            parser.add_argument(flag_of(field), choices=choices, **common)
        elif isinstance(default, int):
            parser.add_argument(flag_of(field), type=int, **common)
        else:  # a float, or None for an optional number
            parser.add_argument(flag_of(field), type=float, **common)


def config_changes(args: argparse.Namespace, config: SimulationConfig) -> dict[str, Any]:
    """The fields the flags in ``args`` set, on top of ``config``.

    A ``<block>-param`` flag adds to the configuration's table for that block, unless the
    block itself is changed (a different law keeps none of the old one's parameters).
    """
    given = vars(args)
    changes: dict[str, Any] = {}
    fields = {f.name: f for f in dataclasses.fields(SimulationConfig)}
    for name, field in fields.items():
        if name not in given or field.metadata.get("kind") == "table" \
                or field.metadata.get("cli") is False:  # a hand-written flag sets it
            continue
        changes[name] = given[name]
    for name, field in fields.items():
        if field.metadata.get("kind") != "table":
            continue
        pairs = given.get(name, [])
        choice = "admittance_model" if name == "admittance_params" else \
            name[: -len(TABLE_SUFFIX)]
        same = choice not in fields or changes.get(choice, getattr(config, choice)) \
            == getattr(config, choice)
        table: dict[str, Any] = dict(getattr(config, name)) if same else {}
        table.update(dict(pairs))
        if not same or table != dict(getattr(config, name)):
            changes[name] = table
    return changes


def merge_into_table(changes: dict[str, Any], config: SimulationConfig, name: str,
                     values: Mapping[str, Any]) -> None:
    """Add ``values`` to the table field ``name`` of ``changes`` (shortcut flags)."""
    if name not in {f.name for f in dataclasses.fields(SimulationConfig)}:
        raise ConfigError(f"no configuration table {name!r}", "cli")
    table = dict(changes.get(name, getattr(config, name)))
    table.update(values)
    changes[name] = table
