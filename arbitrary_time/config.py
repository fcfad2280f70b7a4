"""SimulationConfig: every setting of a run, validated, with TOML and dict round trips."""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

from .exceptions import ConfigError, ParameterError
from .files import read_bytes_bounded
from .integrators import INTEGRATORS
from .parameters import Params, param

MAX_CONFIG_BYTES = 2**20
BLOCK_FIELDS = frozenset({"observer", "observer_params", "controller", "controller_params",
                          "environment", "environment_params", "reference", "reference_params",
                          "admittance_model", "admittance_params"})
if TYPE_CHECKING:
    from .plant_model import PlantParams
    from .sensors import SensorParams


class SimulationConfig(Params):
    """A complete, validated run configuration.

    Every field is declared once, with its unit, range and description; ``atc-sim run``
    generates one flag per field from these declarations (see :mod:`arbitrary_time.cli_options`),
    and a TOML file takes the same names.
    """

    owner = "config"
    robot: str = param("twolink", doc="registered robot name or URDF path", cli=False)
    lock: tuple[str, ...] | None = param(
        None, doc="joints to freeze", kind="names", metavar="JOINT",
        default_text="the robot's own, e.g. Panda's fingers")
    gravity: float | None = param(None, "any", "m/s^2", "gravity along -z",
                                  default_text="the robot's own")
    strict: bool = param(False, doc="refuse URDF defects too (physically inconsistent but "
                         "simulable values)")
    repair_inertia: bool = param(False, doc="make every defective link inertia consistent "
                                 "(printed as a table and recorded, so a replay repeats it)")
    package_dirs: tuple[str, ...] = param(
        (), doc="folder resolving package:// mesh names (repeatable)", kind="names",
        flag="package-dir", metavar="DIR", cli=False)
    duration: float = param(10.0, "positive", "s", "simulated time")
    control_period: float = param(1e-4, "positive", "s", "observer/controller period h")
    plant_step: float | None = param(None, "positive", "s",
                                     "plant integration step; must divide the control period",
                                     default_text="the control period")
    integrator: str = param("rk4", doc="plant integrator", choices=tuple(INTEGRATORS))
    record_every: int = param(0, "nonneg", "", "record one control step in N",
                              default_text="0 = one sample per ms")
    q0: tuple[float, ...] = param((), "any", "rad", "initial configuration",
                                  default_text="q_d(0) + initial offset")
    dq0: tuple[float, ...] = param((), "any", "rad/s", "initial velocity", default_text="0")
    initial_offset: float = param(0.2, "any", "rad", "offset of q(0) from q_d(0) per joint "
                                  "(prismatic: the same fraction of its range as of a turn; "
                                  "kept 1 % inside the limits)")
    observer: str = param("arbitrary_time", doc="force observer", registry="observer")
    observer_params: Mapping[str, Any] = param(
        {}, doc="observer parameter, e.g. T_o1=0.5", kind="table")
    controller: str = param("arbitrary_time", doc="tracking controller",
                            registry="controller")
    controller_params: Mapping[str, Any] = param(
        {}, doc="controller parameter, e.g. T_ec1=1.5", kind="table")
    admittance: bool = param(True, doc="reshape q_d by the admittance model (Eq. 2); "
                             "--no-admittance tracks q_d directly")
    admittance_model: str = param(
        "joint", doc="joint: Eq. (2) in joint space (the paper's); task: task-space admittance "
        "on the estimated wrench (needs a task reference)", registry="admittance")
    admittance_params: Mapping[str, Any] = param(
        {}, doc="admittance model parameter, e.g. Kd=500 (see 'atc-sim list --params')",
        kind="table", registry="admittance")
    environment: str = param("joint_spring", doc="environment producing the true external "
                             "torque", registry="environment")
    environment_params: Mapping[str, Any] = param(
        {}, doc="environment parameter, e.g. ke=10", kind="table", flag="env-param")
    reference: str = param("sinusoid", doc="desired trajectory", registry="reference")
    reference_params: Mapping[str, Any] = param(
        {}, doc="reference parameter, e.g. amplitude=0.3", kind="table")
    torque_limit: str | tuple[float, ...] = param(
        "none", unit="N m", doc="actuator torque limits: none, urdf or values per joint",
        kind="custom", metavar="none|urdf|'T1 T2 ...'")
    noise_q: float | None = param(None, "nonneg", "rad", "std of position noise; the same "
                                  "as --sensor-param noise_q=... (moved into [sensor])",
                                  default_text="0")
    noise_dq: float | None = param(None, "nonneg", "rad/s", "std of velocity noise; the same "
                                   "as --sensor-param noise_dq=... (moved into [sensor])",
                                   default_text="0")
    seed: int = param(0, "nonneg", "", "random seed (of the sensor noise)")
    plant: Mapping[str, Any] = param(
        {}, doc="how the simulated arm differs from the model, e.g. mass_scale=1.2 "
                "payload_mass=1 viscous_friction=0.5 (TOML [plant])", kind="table",
        flag="plant-param")
    identified: str = param(
        "", doc="an 'atc-sim identify' folder: its model.urdf and friction.toml become the "
                "observer's and controller's model, the friction compensated ([plant] still "
                "describes the arm); an extension", metavar="DIR")
    sensor: Mapping[str, Any] = param(
        {}, doc="sensors and actuation, e.g. encoder_counts=4096 delay=1 "
                "velocity=difference (TOML [sensor])", kind="table", flag="sensor-param")

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.robot, str) or not self.robot:
            raise ParameterError("robot", self.robot, "a robot name or URDF path", "config")
        object.__setattr__(self, "torque_limit", _torque_limit(self.torque_limit))
        if not isinstance(self.identified, str):
            raise ParameterError("identified", self.identified, "a folder path", "config")
        if self.identified:
            object.__setattr__(self, "identified", os.path.abspath(self.identified))
        self._move_noise_to_sensor()
        self._expand_preset()
        self._validate_blocks()
        self.plant_params  # noqa: B018  (validates the [plant] table)
        self.sensor_params  # noqa: B018  (validates the [sensor] table)

    def _move_noise_to_sensor(self) -> None:
        """The top-level ``noise_q`` / ``noise_dq`` keys of 0.1 live on in ``[sensor]``."""
        sensor = _noise_into_sensor({"noise_q": self.noise_q, "noise_dq": self.noise_dq},
                                    self.sensor)
        object.__setattr__(self, "sensor", sensor)
        object.__setattr__(self, "noise_q", None)
        object.__setattr__(self, "noise_dq", None)

    def _expand_preset(self) -> None:
        """``[sensor] preset`` fills in its keys (explicit ones win; drive_presets)."""
        if "preset" not in self.sensor:
            return
        from .drive_presets import expand_preset

        names = ("sensor", "control_period", "plant_step", "observer", "observer_params",
                 "controller", "controller_params")
        expanded = expand_preset({k: getattr(self, k) for k in names})
        for key in names:
            object.__setattr__(self, key, expanded[key])

    @property
    def plant_params(self) -> PlantParams:
        """The validated ``[plant]`` section."""
        from .plant_model import PlantParams

        return PlantParams.from_mapping(self.plant)

    @property
    def sensor_params(self) -> SensorParams:
        """The validated ``[sensor]`` section."""
        from .sensors import SensorParams

        return SensorParams.from_mapping(self.sensor)

    def _validate_blocks(self) -> None:
        """Names exist in their registries and parameters are in range (robot-independent)."""
        for name, registry in block_registries().items():
            key = self.admittance_model if name == "admittance" else getattr(self, name)
            if key not in registry:
                what = "admittance model" if name == "admittance" else name
                raise ConfigError(f"unknown {what} {key!r}; choose from "
                                  f"{', '.join(registry)}", name)
            registry[key].Params.from_mapping(getattr(self, f"{name}_params"))
        references = block_registries()["reference"]
        task_ref = references[self.reference].task_space
        if task_ref != block_registries()["admittance"][self.admittance_model].task_space:
            if task_ref:
                raise ConfigError(f"reference {self.reference!r} is a task-space trajectory; "
                                  "it needs the task-space admittance: add --admittance-model "
                                  "task (TOML: admittance_model = \"task\")", "admittance_model")
            task_names = ", ".join(n for n, r in references.items() if r.task_space)
            raise ConfigError(f"reference {self.reference!r} is a joint-space trajectory; "
                              f"admittance_model {self.admittance_model!r} needs a task-space "
                              f"one: add --reference NAME with NAME one of {task_names}, or "
                              "--admittance-model joint", "admittance_model")

    @classmethod
    def field_names(cls) -> list[str]:
        """Every configuration key."""
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None,
                     base: "SimulationConfig | None" = None) -> "SimulationConfig":
        """Apply ``values`` on top of ``base`` (or the defaults); unknown keys are refused."""
        clean = {str(k).replace("-", "_"): v for k, v in (values or {}).items()}
        unknown = sorted(set(clean) - set(cls.field_names()))
        if unknown:
            raise ConfigError(f"unknown configuration key(s) {unknown}; valid keys: "
                              f"{', '.join(cls.field_names())}", "config")
        merged = (base or cls()).to_dict()
        if clean.get("noise_q") is not None or clean.get("noise_dq") is not None:
            # the old keys set the sensor's values, over the base's (checked against a
            # [sensor] table given alongside)
            given = clean.get("sensor")
            if isinstance(given, Mapping):
                sensor = _noise_into_sensor(clean, given)
            else:
                sensor = dict(merged["sensor"])
                sensor.update({k: clean[k] for k in ("noise_q", "noise_dq")
                               if clean.get(k) is not None})
            clean["sensor"] = sensor
            clean["noise_q"] = clean["noise_dq"] = None
        merged.update(clean)
        for k, v in merged.items():
            if isinstance(v, list):
                merged[k] = tuple(v)
        try:
            return cls(**merged)
        except TypeError as exc:
            raise ConfigError(str(exc), "config") from exc

    def updated(self, changes: Mapping[str, Any]) -> "SimulationConfig":
        """A copy with ``changes`` ({field: value}) checked alone, what a sweep does per run:
        each changed field against its declaration, then the sections those fields belong to
        (a block with its parameters, the reference with the admittance model, ``[plant]``,
        ``[sensor]``, ``torque_limit``), not the whole configuration again. Equal to
        ``replace(**changes)``; the old top-level noise keys go through :meth:`replace`.

        Raises:
            ConfigError: an unknown field or an invalid value.
        """
        if {"noise_q", "noise_dq"} & set(changes):
            return self.replace(**changes)
        fields = {f.name: f for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - set(fields))
        if unknown:
            raise ConfigError(f"unknown configuration key(s) {unknown}; valid keys: "
                              f"{', '.join(fields)}", "config")
        new = copy.copy(self)
        for name, value in changes.items():
            new.__dict__[name] = new._checked(fields[name],
                                              tuple(value) if isinstance(value, list) else value)
        names = set(changes)
        if "robot" in names and (not isinstance(new.robot, str) or not new.robot):
            raise ParameterError("robot", new.robot, "a robot name or URDF path", "config")
        if "torque_limit" in names:
            new.__dict__["torque_limit"] = _torque_limit(new.torque_limit)
        if names & BLOCK_FIELDS:
            new._validate_blocks()
        if "plant" in names:
            new.plant_params  # noqa: B018  (validates the [plant] table)
        if "sensor" in names:
            new.sensor_params  # noqa: B018  (validates the [sensor] table)
        return new

    def replace(self, **changes: Any) -> "SimulationConfig":
        """A copy with some fields changed (validated)."""
        return self.from_mapping(changes, base=self)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON/TOML-friendly dict (tuples as lists, None kept)."""
        out: dict[str, Any] = {}
        for name in _FIELD_NAMES:
            v = self.__dict__[name]
            if type(v) is tuple:
                v = list(v)
            elif isinstance(v, dict):  # a table (normalized to a dict by its check)
                v = {k: list(x) if type(x) is tuple else x for k, x in v.items()}
            out[name] = v
        return out


_FIELD_NAMES = tuple(SimulationConfig.field_names())


def block_registries() -> dict[str, Mapping[str, Any]]:
    """The registry behind each ``<name>`` / ``<name>_params`` pair of fields."""
    from .controllers import ADMITTANCE_MODELS, CONTROLLERS
    from .environments import ENVIRONMENTS
    from .observers import OBSERVERS
    from .references import REFERENCES

    return {"observer": OBSERVERS, "controller": CONTROLLERS, "environment": ENVIRONMENTS,
            "reference": REFERENCES, "admittance": ADMITTANCE_MODELS}


def _noise_into_sensor(old: Mapping[str, Any], sensor: Mapping[str, Any]) -> dict[str, Any]:
    """``sensor`` with the old top-level noise keys moved in; a disagreement is an error."""
    out = dict(sensor)
    for name in ("noise_q", "noise_dq"):
        value = old.get(name)
        if value is None:
            continue
        if name in out and out[name] != value:
            raise ConfigError(f"{name} = {value!r} and sensor.{name} = {out[name]!r} disagree; "
                              f"set it only in [sensor]", name)
        out[name] = value
    return out


def _torque_limit(value: Any) -> str | tuple[float, ...]:
    """'none', 'urdf' or positive finite values [N m]."""
    expected = "'none', 'urdf' or positive values"
    if isinstance(value, str):
        if value not in ("none", "urdf"):
            raise ParameterError("torque_limit", value, expected, "config")
        return value
    items = value if isinstance(value, (list, tuple)) else (value,)
    vals = []
    for i, x in enumerate(items):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise ParameterError(f"torque_limit[{i}]", x, "a finite number", "config")
        vals.append(float(x))
    if not vals or min(vals) <= 0:
        raise ParameterError("torque_limit", value, expected, "config")
    return tuple(vals)


def load_config_file(path: str | Path, base: SimulationConfig | None = None) -> SimulationConfig:
    """Read a TOML file (or a run's metadata.json) into a SimulationConfig.

    A relative ``robot`` path, ``package_dirs`` entry or ``reference_params.path`` is resolved
    against the file's folder.

    Raises:
        ConfigError: unreadable file, bad TOML/JSON, unknown keys, bad values.
    """
    import json

    path = Path(path)
    raw = read_bytes_bounded(path, MAX_CONFIG_BYTES, "configuration file", ConfigError)
    try:
        if path.suffix == ".json":
            data = json.loads(raw.decode("utf-8"))
            data = data.get("config", data) if isinstance(data, dict) else data
        else:
            data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"invalid configuration file: {exc}", str(path)) from exc
    except RecursionError as exc:
        raise ConfigError("invalid configuration file: nested too deeply", str(path)) from exc
    if not isinstance(data, dict):
        raise ConfigError("the configuration must be a table of keys", str(path))
    return config_from_table(data, path.parent, str(path), base=base)


def config_from_table(data: dict[str, Any], folder: Path, where: str,
                      base: SimulationConfig | None = None) -> SimulationConfig:
    """A SimulationConfig from a table of keys read from a file in ``folder``.

    A relative ``robot`` path, ``package_dirs`` entry or ``reference_params.path`` is resolved
    against ``folder``; errors name ``where`` (the file or table).
    """
    robot = data.get("robot")
    if isinstance(robot, str) and (robot.endswith(".urdf") or "/" in robot):
        if not Path(robot).is_absolute():
            data["robot"] = os.path.abspath(folder / robot)
    dirs = data.get("package_dirs")
    if isinstance(dirs, list):
        data["package_dirs"] = [os.path.abspath(folder / d) if isinstance(d, str) else d
                                for d in dirs]
    plant = data.get("plant")
    if isinstance(plant, dict) and isinstance(plant.get("urdf"), str) and \
            (plant["urdf"].endswith(".urdf") or "/" in plant["urdf"]) and \
            not Path(plant["urdf"]).is_absolute():
        plant["urdf"] = os.path.realpath(folder / plant["urdf"])
    if isinstance(plant, dict) and isinstance(plant.get("mjcf"), str) and plant["mjcf"] \
            and not Path(plant["mjcf"]).is_absolute():
        plant["mjcf"] = os.path.realpath(folder / plant["mjcf"])
    identified = data.get("identified")
    if isinstance(identified, str) and identified and not Path(identified).is_absolute():
        data["identified"] = os.path.abspath(folder / identified)
    ref = data.get("reference_params")
    if isinstance(ref, dict) and isinstance(ref.get("path"), str) and ref["path"] \
            and not Path(ref["path"]).is_absolute():
        ref["path"] = os.path.abspath(folder / ref["path"])
    try:
        return SimulationConfig.from_mapping(data, base=base)
    except ConfigError as exc:
        exc.where = f"{where}: {exc.where}"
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
