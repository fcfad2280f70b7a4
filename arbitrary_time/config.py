"""SimulationConfig: every setting of a run, validated, with TOML and dict round trips."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any, Mapping

from .exceptions import ConfigError, ParameterError


def _frozen(mapping: Mapping[str, Any] | None, where: str) -> dict[str, Any]:
    if mapping is None:
        return {}
    if not isinstance(mapping, Mapping):
        raise ConfigError(f"expected a table of parameters, got {mapping!r}", where)
    return {str(k).replace("-", "_"): (tuple(v) if isinstance(v, list) else v)
            for k, v in mapping.items()}


@dataclasses.dataclass(frozen=True)
class SimulationConfig:
    """A complete, validated run configuration (see ``atc-sim run --help`` for units)."""

    robot: str = "twolink"
    lock: tuple[str, ...] | None = None
    gravity: float | None = None
    duration: float = 10.0  # [s]
    control_period: float = 1e-4  # [s]
    plant_step: float | None = None  # [s]
    integrator: str = "rk4"
    record_every: int = 0
    q0: tuple[float, ...] = ()
    dq0: tuple[float, ...] = ()
    initial_offset: float = 0.2  # [rad]
    observer: str = "arbitrary_time"
    observer_params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    controller: str = "arbitrary_time"
    controller_params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    admittance: bool = True
    admittance_params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    environment: str = "joint_spring"
    environment_params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    reference: str = "sinusoid"
    reference_params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    torque_limit: str | tuple[float, ...] = "none"
    noise_q: float = 0.0  # [rad]
    noise_dq: float = 0.0  # [rad/s]
    seed: int = 0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("duration", "control_period"):
            _positive(name, getattr(self, name))
        if self.plant_step is not None:
            _positive("plant_step", self.plant_step)
        if self.gravity is not None:
            _finite("gravity", self.gravity)
        for name in ("noise_q", "noise_dq"):
            if _finite(name, getattr(self, name)) < 0:
                raise ParameterError(name, getattr(self, name), "a finite number >= 0",
                                     "config")
        _finite("initial_offset", self.initial_offset)
        for name in ("record_every", "seed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ParameterError(name, v, "a whole number >= 0", "config")
        if self.integrator not in ("rk4", "semi_implicit_euler"):
            raise ParameterError("integrator", self.integrator,
                                 "one of ['rk4', 'semi_implicit_euler']", "config")
        if not isinstance(self.robot, str) or not self.robot:
            raise ParameterError("robot", self.robot, "a robot name or URDF path", "config")
        if not isinstance(self.admittance, bool):
            raise ParameterError("admittance", self.admittance, "true or false", "config")
        for name in ("q0", "dq0"):
            set_(self, name, tuple(_finite(f"{name}[{i}]", x)
                                   for i, x in enumerate(_as_tuple(getattr(self, name)))))
        if self.lock is not None:
            set_(self, "lock", tuple(str(x) for x in _as_tuple(self.lock)))
        tl = self.torque_limit
        if isinstance(tl, str):
            if tl not in ("none", "urdf"):
                raise ParameterError("torque_limit", tl, "'none', 'urdf' or positive values",
                                     "config")
        else:
            vals = tuple(_finite(f"torque_limit[{i}]", x) for i, x in enumerate(_as_tuple(tl)))
            if not vals or min(vals) <= 0:
                raise ParameterError("torque_limit", tl, "'none', 'urdf' or positive values",
                                     "config")
            set_(self, "torque_limit", vals)
        for name in ("observer", "controller", "environment", "reference"):
            if not isinstance(getattr(self, name), str):
                raise ParameterError(name, getattr(self, name), "a registered name", "config")
            set_(self, f"{name}_params", _frozen(getattr(self, f"{name}_params"),
                                                 f"{name}_params"))
        set_(self, "admittance_params", _frozen(self.admittance_params, "admittance_params"))
        self._validate_blocks()

    def _validate_blocks(self) -> None:
        """Names exist in their registries and parameters are in range (robot-independent)."""
        from .controllers import CONTROLLERS, AdmittanceParams
        from .environments import ENVIRONMENTS
        from .observers import OBSERVERS
        from .references import REFERENCES

        for name, registry in (("observer", OBSERVERS), ("controller", CONTROLLERS),
                               ("environment", ENVIRONMENTS), ("reference", REFERENCES)):
            key = getattr(self, name)
            if key not in registry:
                raise ConfigError(f"unknown {name} {key!r}; choose from "
                                  f"{', '.join(registry)}", name)
            registry[key].Params.from_mapping(getattr(self, f"{name}_params"))
        AdmittanceParams.from_mapping(self.admittance_params)

    @classmethod
    def field_names(cls) -> list[str]:
        """Every configuration key."""
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any],
                     base: "SimulationConfig | None" = None) -> "SimulationConfig":
        """Apply ``values`` on top of ``base`` (or the defaults); unknown keys are refused."""
        clean = {str(k).replace("-", "_"): v for k, v in values.items()}
        unknown = sorted(set(clean) - set(cls.field_names()))
        if unknown:
            raise ConfigError(f"unknown configuration key(s) {unknown}; valid keys: "
                              f"{', '.join(cls.field_names())}", "config")
        merged = (base or cls()).to_dict()
        merged.update(clean)
        for k, v in merged.items():
            if isinstance(v, list):
                merged[k] = tuple(v)
        try:
            return cls(**merged)
        except TypeError as exc:
            raise ConfigError(str(exc), "config") from exc

    def replace(self, **changes: Any) -> "SimulationConfig":
        """A copy with some fields changed (validated)."""
        return self.from_mapping(changes, base=self)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON/TOML-friendly dict (tuples as lists, None kept)."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, tuple):
                v = list(v)
            elif isinstance(v, Mapping):
                v = {k: list(x) if isinstance(x, tuple) else x for k, x in v.items()}
            out[f.name] = v
        return out


def _as_tuple(value: Any) -> tuple:
    if isinstance(value, (list, tuple)):
        return tuple(value)
    return (value,)


def _finite(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(name, value, "a finite number", "config")
    return float(value)


def _positive(name: str, value: Any) -> float:
    if _finite(name, value) <= 0:
        raise ParameterError(name, value, "a finite number > 0", "config")
    return float(value)


def load_config_file(path: str | Path, base: SimulationConfig | None = None) -> SimulationConfig:
    """Read a TOML file (or a run's metadata.json) into a SimulationConfig.

    A relative ``robot`` path or ``reference_params.path`` is resolved against the file's folder.

    Raises:
        ConfigError: unreadable file, bad TOML/JSON, unknown keys, bad values.
    """
    import json

    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read the configuration file: {exc.strerror}",
                          str(path)) from exc
    try:
        if path.suffix == ".json":
            data = json.loads(raw.decode("utf-8"))
            data = data.get("config", data) if isinstance(data, dict) else data
        else:
            data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"invalid configuration file: {exc}", str(path)) from exc
    if not isinstance(data, dict):
        raise ConfigError("the configuration must be a table of keys", str(path))
    robot = data.get("robot")
    if isinstance(robot, str) and (robot.endswith(".urdf") or "/" in robot):
        if not Path(robot).is_absolute():
            data["robot"] = str((path.parent / robot).resolve())
    ref = data.get("reference_params")
    if isinstance(ref, dict) and isinstance(ref.get("path"), str) and ref["path"] \
            and not Path(ref["path"]).is_absolute():
        ref["path"] = str((path.parent / ref["path"]).resolve())
    try:
        return SimulationConfig.from_mapping(data, base=base)
    except ConfigError as exc:
        exc.where = f"{path}: {exc.where}"
        exc.args = (f"{exc.what} ({exc.where})",)
        raise


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def to_toml(config: SimulationConfig) -> str:
    """TOML text that :func:`load_config_file` reads back into an equal config."""
    scalars, tables = [], []
    for k, v in config.to_dict().items():
        if v is None:
            continue
        if isinstance(v, dict):
            body = "".join(f"{kk} = {_toml_value(vv)}\n" for kk, vv in v.items())
            tables.append(f"\n[{k}]\n{body}")
        else:
            scalars.append(f"{k} = {_toml_value(v)}\n")
    return "".join(scalars) + "".join(tables)
