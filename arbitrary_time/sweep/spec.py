"""Sweep specifications: a base run configuration plus axes over any configuration key.

A spec is a TOML file::

    [sweep]
    name = "gains"                # optional label
    seed = 7                      # default seed of the random axes
    keep = ["t", "e1", "s_ec"]    # arrays stored per run (default: every recorded array)

    [base]                        # any `atc-sim run` configuration (or base = "run.toml")
    robot = "twolink"
    duration = 4.0

    [[axis]]                      # explicit values of one key ...
    key = "controller_params.T_ec1"
    values = [0.5, 1.0, 2.0]

    [[axis]]                      # ... or an evenly spaced grid: start, stop, count
    key = "observer_params.T_o2"
    linspace = [0.5, 2.0, 4]

    [[axis]]                      # ... or seeded random samples in a box of one or more keys
    sample = "uniform"            # or "latin_hypercube"
    samples = 1000
    ranges = { q0 = "joint_limits", "controller_params.T_ec2" = [0.5, 2.0] }

The runs are the Cartesian product of the axes (a random axis is one dimension of
``samples`` points). Keys are configuration field names, dotted for a key inside a table
(``controller_params.T_ec1``, ``sensor.noise_dq``); they are checked against whatever fields
:class:`~arbitrary_time.config.SimulationConfig` declares, so new configuration sections work
without changes here. Every run's configuration is built and validated before anything runs.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import tomllib
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..config import SimulationConfig, config_from_table, load_config_file
from ..exceptions import ArbitraryTimeError, ConfigError

SAMPLERS = ("uniform", "latin_hypercube")
JOINT_LIMITS = "joint_limits"
UNBOUNDED_RANGE = (-math.pi, math.pi)  # [rad] used for joints without finite limits
MAX_RUNS = 1_000_000


@dataclasses.dataclass(frozen=True)
class Axis:
    """One dimension of a sweep: ``len(points)`` values of the keys in ``keys``.

    Attributes:
        keys: dotted configuration keys the axis sets.
        points: one tuple of values (one per key) per position along the axis.
        kind: ``values``, ``linspace``, ``uniform`` or ``latin_hypercube``.
    """

    keys: tuple[str, ...]
    points: tuple[tuple[Any, ...], ...]
    kind: str

    @property
    def is_grid(self) -> bool:
        """A list or linspace of one scalar key (plottable against its values)."""
        return (self.kind in ("values", "linspace") and len(self.keys) == 1
                and all(_is_number(p[0]) for p in self.points))


@dataclasses.dataclass(frozen=True)
class Point:
    """One run of a sweep: its position, the values its axes set and its configuration."""

    index: int
    values: Mapping[str, Any]
    config: SimulationConfig


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A parsed, validated sweep.

    Attributes:
        name: label of the sweep.
        base: the configuration every run starts from.
        axes: the dimensions (runs = their product).
        keep: arrays stored per run; () stores every recorded array.
        points: every run, in order.
        source: the spec file, or "".
    """

    name: str
    base: SimulationConfig
    axes: tuple[Axis, ...]
    keep: tuple[str, ...]
    points: tuple[Point, ...]
    source: str = ""

    @property
    def axis_keys(self) -> list[str]:
        """Every key an axis sets, in axis order."""
        return [k for axis in self.axes for k in axis.keys]


# --------------------------------------------------------------------------------------------
def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a sweep spec file.

    Raises:
        ConfigError: unreadable file, bad TOML, unknown key, bad axis, or any run whose
            configuration is invalid (naming the run and the key).
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read the sweep spec: {exc.strerror}", str(path)) from exc
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"invalid sweep spec: {exc}", str(path)) from exc
    try:
        return parse_spec(data, folder=path.parent, source=str(path))
    except ConfigError as exc:
        raise ConfigError(exc.what, f"{path}: {exc.where}" if exc.where else str(path)) \
            from None


def parse_spec(data: Mapping[str, Any], folder: Path | None = None,
               source: str = "") -> SweepSpec:
    """Validate a spec given as a dict (the TOML file's tables); see the module docstring."""
    folder = Path(folder) if folder is not None else Path.cwd()
    unknown = sorted(set(data) - {"sweep", "base", "axis"})
    if unknown:
        raise ConfigError(f"unknown top-level key(s) {unknown}; a spec has [sweep], [base] "
                          f"and [[axis]]", "spec")
    head = _table(data.get("sweep", {}), "sweep")
    _only(head, ("name", "seed", "keep"), "sweep")
    seed = _whole(head.get("seed", 0), "sweep.seed")
    keep = head.get("keep", [])
    if not isinstance(keep, list) or not all(isinstance(k, str) and k for k in keep):
        raise ConfigError("keep must be a list of array names", "sweep.keep")
    base = _base(data.get("base", {}), folder)
    raw_axes = data.get("axis", [])
    if not isinstance(raw_axes, list):
        raise ConfigError("axes are given as [[axis]] tables", "axis")
    axes = tuple(parse_axis(_table(a, f"axis[{i}]"), base, seed + i, f"axis[{i}]")
                 for i, a in enumerate(raw_axes))
    seen: dict[str, int] = {}
    for i, axis in enumerate(axes):
        for key in axis.keys:
            if key in seen:
                raise ConfigError(f"key {key!r} is set by axis[{seen[key]}] and axis[{i}]",
                                  f"axis[{i}]")
            seen[key] = i
    points = build_points(base, axes)
    return SweepSpec(str(head.get("name", Path(source).stem if source else "sweep")), base,
                     axes, tuple(keep), points, source)


def _base(raw: Any, folder: Path) -> SimulationConfig:
    """``[base]`` as a table, or ``base = "file.toml"`` (a run config, relative to the spec)."""
    if isinstance(raw, str):
        path = Path(raw) if Path(raw).is_absolute() else folder / raw
        return load_config_file(path)
    return config_from_table(dict(_table(raw, "base")), folder, "base")


def parse_axis(raw: Mapping[str, Any], base: SimulationConfig, default_seed: int,
               where: str) -> Axis:
    """One ``[[axis]]`` table (``values``, ``linspace`` or ``sample``) as an :class:`Axis`."""
    forms = [k for k in ("values", "linspace", "sample") if k in raw]
    if len(forms) != 1:
        raise ConfigError("an axis has exactly one of values = [...], linspace = [start, "
                          "stop, count] or sample = 'uniform' | 'latin_hypercube'", where)
    form = forms[0]
    if form == "sample":
        _only(raw, ("sample", "samples", "seed", "ranges"), where)
        return _sample_axis(raw, base, default_seed, where)
    _only(raw, ("key", "keys", form), where)
    keys = _axis_keys(raw, where)
    if form == "linspace":
        lin = raw["linspace"]
        if (len(keys) != 1 or not isinstance(lin, list) or len(lin) != 3
                or not all(_is_number(x) for x in lin[:2])
                or isinstance(lin[2], bool) or not isinstance(lin[2], int) or lin[2] < 1):
            raise ConfigError("linspace = [start, stop, count] sets one key, count >= 1",
                              where)
        points = tuple((float(x),) for x in np.linspace(lin[0], lin[1], lin[2]))
        return Axis(keys, points, "linspace")
    values = raw["values"]
    if not isinstance(values, list) or not values:
        raise ConfigError("values must be a non-empty list", where)
    if len(keys) == 1:
        points = tuple((v,) for v in values)
    else:
        if not all(isinstance(v, list) and len(v) == len(keys) for v in values):
            raise ConfigError(f"with keys = {list(keys)} each value is a list of "
                              f"{len(keys)} values (one per key)", where)
        points = tuple(tuple(v) for v in values)
    return Axis(keys, points, "values")


def _axis_keys(raw: Mapping[str, Any], where: str) -> tuple[str, ...]:
    if ("key" in raw) == ("keys" in raw):
        raise ConfigError("an axis names its key with key = '...' (or keys = [...])", where)
    keys = [raw["key"]] if "key" in raw else raw["keys"]
    if not isinstance(keys, list) or not keys or not all(isinstance(k, str) and k
                                                         for k in keys):
        raise ConfigError("key must be a configuration key, keys a list of them", where)
    for key in keys:
        check_key(key, where)
    return tuple(keys)


def _sample_axis(raw: Mapping[str, Any], base: SimulationConfig, default_seed: int,
                 where: str) -> Axis:
    """Seeded samples of a box: each key's range is [low, high] (scalars), [[lows], [highs]]
    (vectors) or "joint_limits" (q0 / dq0 of the base robot).
    """
    kind = raw["sample"]
    if kind not in SAMPLERS:
        raise ConfigError(f"sample = {kind!r}; choose from {', '.join(SAMPLERS)}", where)
    n = raw.get("samples")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError("samples must be a whole number >= 1", f"{where}.samples")
    seed = _whole(raw.get("seed", default_seed), f"{where}.seed")
    ranges = _table(raw.get("ranges"), f"{where}.ranges")
    if not ranges:
        raise ConfigError("ranges = { key = [low, high], ... } names at least one key", where)
    keys, lows, highs = [], [], []
    for key, spec in ranges.items():
        check_key(key, f"{where}.ranges")
        lo, hi, vector = _box(key, spec, base, f"{where}.ranges.{key}")
        keys.append((key, lo.size, vector))
        lows.append(lo)
        highs.append(hi)
    low, high = np.concatenate(lows), np.concatenate(highs)
    u = unit_samples(kind, n, low.size, seed)
    x = low + (high - low) * u
    points, start = [], 0
    columns = []
    for key, size, vector in keys:
        block = x[:, start:start + size]
        columns.append([list(map(float, row)) if vector else float(row[0]) for row in block])
        start += size
    points = [tuple(col[i] for col in columns) for i in range(n)]
    return Axis(tuple(k for k, _, _ in keys), tuple(points), kind)


def unit_samples(kind: str, n: int, dim: int, seed: int) -> np.ndarray:
    """``n`` points in the unit cube [0, 1)^dim, shape (n, dim).

    ``uniform``: ``numpy.random.default_rng(seed).random((n, dim))`` (row by row, so a box
    sample equals drawing each row with ``rng.uniform(low, high)`` in turn).
    ``latin_hypercube``: every column has exactly one point in each of the n strata
    [k/n, (k+1)/n), in an independent random order, jittered uniformly inside the stratum.
    """
    rng = np.random.default_rng(seed)
    if kind == "uniform":
        return rng.random((n, dim))
    strata = np.stack([rng.permutation(n) for _ in range(dim)], axis=1)
    return (strata + rng.random((n, dim))) / n


def _box(key: str, spec: Any, base: SimulationConfig,
         where: str) -> tuple[np.ndarray, np.ndarray, bool]:
    """(low, high, is_vector) of one key's sampling range."""
    if spec == JOINT_LIMITS:
        if key not in ("q0", "dq0"):
            raise ConfigError("'joint_limits' is a range for q0 only", where)
        if key == "dq0":
            raise ConfigError("dq0 has no joint limits; give [[lows], [highs]]", where)
        lo, hi = joint_box(base)
        return lo, hi, True
    if (isinstance(spec, list) and len(spec) == 2 and all(_is_number(x) for x in spec)):
        lo, hi, vector = np.array([float(spec[0])]), np.array([float(spec[1])]), False
    elif (isinstance(spec, list) and len(spec) == 2 and all(isinstance(s, list) for s in spec)
          and len(spec[0]) == len(spec[1]) > 0
          and all(_is_number(x) for s in spec for x in s)):
        lo, hi, vector = np.array(spec[0], float), np.array(spec[1], float), True
    else:
        raise ConfigError("a range is [low, high], [[lows], [highs]] or 'joint_limits'", where)
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi >= lo)):
        raise ConfigError("a range needs finite low <= high", where)
    return lo, hi, vector


def joint_box(config: SimulationConfig) -> tuple[np.ndarray, np.ndarray]:
    """The position limits of the configuration's robot [rad or m], as
    :meth:`~arbitrary_time.model.RobotModel.random_configuration` samples them (no or
    huge limits: ±π).
    """
    from ..simulation import robot_from_config

    model = robot_from_config(config)
    if not model.is_vector_space:
        raise ConfigError(f"{model.name} has continuous joints (nq != nv); give q0's range "
                          "as [[lows], [highs]]", "ranges.q0")
    lo, hi = model.lower_limit.copy(), model.upper_limit.copy()
    bad = ~(np.isfinite(lo) & np.isfinite(hi) & (hi > lo) & (hi - lo < 1e6))
    lo[bad], hi[bad] = UNBOUNDED_RANGE
    return lo, hi


# --------------------------------------------------------------------------------------------
def check_key(key: str, where: str) -> None:
    """Refuse a dotted key whose first part is not a configuration field."""
    head = key.split(".", 1)[0]
    fields = SimulationConfig.field_names()
    if head not in fields or any(not part for part in key.split(".")):
        raise ConfigError(f"unknown configuration key {key!r}; keys start with one of "
                          f"{', '.join(fields)}", where)


def set_key(table: dict[str, Any], key: str, value: Any) -> None:
    """``table[a][b]... = value`` for ``key = "a.b..."``, creating missing sub-tables."""
    parts = key.split(".")
    node = table
    for i, part in enumerate(parts[:-1]):
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        elif isinstance(child, Mapping):
            child = node[part] = dict(child)
        else:
            raise ConfigError(f"{'.'.join(parts[:i + 1])!r} is not a table, so "
                              f"{key!r} cannot be set", key)
        node = child
    node[parts[-1]] = value


def resolve(base: SimulationConfig, values: Mapping[str, Any]) -> SimulationConfig:
    """The configuration of ``base`` with every dotted key of ``values`` set (validated)."""
    table = base.to_dict()
    for key, value in values.items():
        set_key(table, key, value)
    return SimulationConfig.from_mapping(table)


def build_points(base: SimulationConfig, axes: Sequence[Axis]) -> tuple[Point, ...]:
    """Every run: the product of the axes, each configuration resolved and validated.

    Raises:
        ConfigError: too many runs, an invalid run configuration (naming the run), a q0 / dq0
            of the wrong length for the robot, or two runs with the same configuration.
    """
    total = math.prod(len(a.points) for a in axes)
    if total > MAX_RUNS:
        raise ConfigError(f"the axes make {total} runs; at most {MAX_RUNS}", "axis")
    points: list[Point] = []
    for index, combo in enumerate(itertools.product(*(a.points for a in axes))):
        values = {k: v for axis, vals in zip(axes, combo) for k, v in zip(axis.keys, vals)}
        try:
            config = resolve(base, values)
        except ArbitraryTimeError as exc:
            raise ConfigError(f"run {index} ({_describe(values)}): {exc}", "axis") from None
        points.append(Point(index, values, config))
    _check_sizes(points)
    from .runs import run_id

    ids: dict[str, int] = {}
    for p in points:
        rid = run_id(p.config)
        if rid in ids:
            raise ConfigError(f"runs {ids[rid]} and {p.index} have the same configuration",
                              "axis")
        ids[rid] = p.index
    return tuple(points)


def _check_sizes(points: Sequence[Point]) -> None:
    """q0 / dq0 lengths against each robot (loaded once per distinct robot)."""
    from ..simulation import robot_from_config

    sizes: dict[tuple, tuple[int, int]] = {}
    for p in points:
        c = p.config
        if not c.q0 and not c.dq0:
            continue
        key = (c.robot, c.lock, c.gravity, c.strict, c.repair_inertia, c.package_dirs)
        if key not in sizes:
            model = robot_from_config(c)
            sizes[key] = (model.nq, model.nv)
        nq, nv = sizes[key]
        if (c.q0 and len(c.q0) != nq) or (c.dq0 and len(c.dq0) != nv):
            raise ConfigError(f"run {p.index}: {c.robot} needs q0 of {nq} and dq0 of {nv} "
                              f"values, got {len(c.q0)} and {len(c.dq0)}", "axis")


def _describe(values: Mapping[str, Any]) -> str:
    return ", ".join(f"{k} = {v!r}" for k, v in values.items()) or "base"


def _table(value: Any, where: str) -> Mapping[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError("expected a table", where)
    return value


def _only(table: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ConfigError(f"unknown key(s) {unknown}; allowed: {', '.join(allowed)}", where)


def _whole(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ConfigError(f"{value!r} is not a whole number >= 0", where)
    return value


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
