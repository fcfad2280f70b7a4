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

import copy
import dataclasses
import hashlib
import itertools
import json
import math
import tomllib
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..config import SimulationConfig, config_from_table, load_config_file
from ..exceptions import ArbitraryTimeError, ConfigError
from ..files import read_bytes_bounded

SAMPLERS = ("uniform", "latin_hypercube")
JOINT_LIMITS = "joint_limits"
UNBOUNDED_RANGE = (-math.pi, math.pi)  # [rad] used for joints without finite limits
MAX_RUNS = 1_000_000
MAX_SPEC_BYTES = 2**20
MAX_SAMPLE_VALUES = 50_000_000  # numbers drawn by one sample axis
VALIDATION_BAR = 2000  # runs from which validating draws a progress bar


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
    run_id: str = ""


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
        identity: digest of what the spec asks for apart from its name and a sample axis's
            count (the first N samples are the same for any count), naming a sweep folder's
            owner.
        text: the spec file's bytes (copied beside the runs), or b"".
    """

    name: str
    base: SimulationConfig
    axes: tuple[Axis, ...]
    keep: tuple[str, ...]
    points: tuple[Point, ...]
    source: str = ""
    identity: str = ""
    text: bytes = b""

    @property
    def axis_keys(self) -> list[str]:
        """Every key an axis sets, in axis order."""
        return [k for axis in self.axes for k in axis.keys]


# --------------------------------------------------------------------------------------------
def load_spec(path: str | Path, progress: bool = False) -> SweepSpec:
    """Read and validate a sweep spec file.

    Raises:
        ConfigError: unreadable file, bad TOML, unknown key, bad axis, or any run whose
            configuration is invalid (naming the run and the key).
    """
    path = Path(path)
    data, raw = read_spec_file(path)
    return parse_spec_file(data, path, raw, progress)


def read_spec_file(path: Path) -> tuple[dict[str, Any], bytes]:
    """(the tables, the bytes) of a spec file, read through the toolkit's bounded reader
    (a regular file of at most :data:`MAX_SPEC_BYTES`).

    Raises:
        ConfigError: not a regular file (FIFO, device, folder), too large, unreadable, not
            UTF-8 or not TOML.
    """
    raw = read_bytes_bounded(path, MAX_SPEC_BYTES, "sweep spec", ConfigError)
    try:
        return tomllib.loads(raw.decode("utf-8")), raw
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"invalid sweep spec: {exc}", str(path)) from exc
    except RecursionError:
        raise ConfigError("invalid sweep spec: nested too deeply", str(path)) from None


def parse_spec_file(data: Mapping[str, Any], path: Path, raw: bytes,
                    progress: bool = False) -> SweepSpec:
    """:func:`parse_spec` of a file's tables, errors naming the file."""
    try:
        spec = parse_spec(data, folder=path.parent, source=str(path), progress=progress)
    except ConfigError as exc:
        raise ConfigError(exc.what, f"{path}: {exc.where}" if exc.where else str(path)) \
            from None
    return dataclasses.replace(spec, text=raw)


def parse_spec(data: Mapping[str, Any], folder: Path | None = None,
               source: str = "", progress: bool = False) -> SweepSpec:
    """Validate a spec given as a dict (the TOML file's tables); see the module docstring.

    Every count is checked against :data:`MAX_RUNS` before anything is allocated;
    ``progress`` draws a bar on stderr while a large sweep's runs are validated.
    """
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
    name = head.get("name", Path(source).stem if source else "sweep")
    if not isinstance(name, str) or not name or len(name) > 200:
        raise ConfigError("name must be a text of 1 to 200 characters", "sweep.name")
    raw_axes = data.get("axis", [])
    if not isinstance(raw_axes, list):
        raise ConfigError("axes are given as [[axis]] tables", "axis")
    tables = [_table(a, f"axis[{i}]") for i, a in enumerate(raw_axes)]
    _check_count(math.prod(axis_length(a, f"axis[{i}]") for i, a in enumerate(tables)))
    base = _base(data.get("base", {}), folder)
    axes = tuple(parse_axis(a, base, seed + i, f"axis[{i}]") for i, a in enumerate(tables))
    seen: dict[str, int] = {}
    for i, axis in enumerate(axes):
        for key in axis.keys:
            if key in seen:
                raise ConfigError(f"key {key!r} is set by axis[{seen[key]}] and axis[{i}]",
                                  f"axis[{i}]")
            seen[key] = i
    points = build_points(base, axes, progress=progress)
    check_blocks(points, tuple(keep))
    identity = spec_identity(base, tables, keep, seed)
    return SweepSpec(name, base, axes, tuple(keep), points, source, identity)


def spec_identity(base: SimulationConfig, axes: Sequence[Mapping[str, Any]],
                  keep: Sequence[str], seed: int) -> str:
    """SHA-256 of what a spec asks for, apart from its name (a label) and a sample axis's
    count (its first N samples are the same for every count, so a reduced certificate shares
    the full one's folder).
    """
    plain = [{k: v for k, v in a.items() if not ("sample" in a and k == "samples")}
             for a in axes]
    text = json.dumps({"base": base.to_dict(), "axes": plain, "keep": sorted(keep),
                       "seed": seed}, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def axis_length(raw: Mapping[str, Any], where: str) -> int:
    """How many points an ``[[axis]]`` table gives, checked before any is made.

    Raises:
        ConfigError: a count that is not a whole number >= 1 or exceeds :data:`MAX_RUNS`.
    """
    if "linspace" in raw:
        lin = raw["linspace"]
        n = lin[2] if isinstance(lin, list) and len(lin) == 3 else None
        what = "linspace = [start, stop, count] sets one key, count >= 1"
    elif "sample" in raw:
        n, what = raw.get("samples"), "samples must be a whole number >= 1"
    else:
        values = raw.get("values")
        return len(values) if isinstance(values, list) else 1
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(what, where)
    if n > MAX_RUNS:
        raise ConfigError(f"the axis makes {n} runs; at most {MAX_RUNS}", where)
    return n


def _check_count(total: int) -> None:
    if total > MAX_RUNS:
        raise ConfigError(f"the axes make {total} runs; at most {MAX_RUNS}", "axis")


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
                or axis_length(raw, where) < 1):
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
    n = axis_length(raw, f"{where}.samples")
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
    if n * low.size > MAX_SAMPLE_VALUES:
        raise ConfigError(f"{n} samples of {low.size} values are more than "
                          f"{MAX_SAMPLE_VALUES} numbers", f"{where}.samples")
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


# Fields SimulationConfig validates together (a block's name with its parameters, the
# reference with the admittance model it needs, the old noise keys with [sensor]); every other
# field is checked on its own. A sweep validates each group of axes that touch one of these
# sections over its own combinations only, not the whole product.
COUPLED_FIELDS = (("observer", "observer_params"), ("controller", "controller_params"),
                  ("environment", "environment_params"),
                  ("reference", "reference_params", "admittance_model", "admittance_params"),
                  ("noise_q", "noise_dq", "sensor"))


def section_of(key: str) -> tuple[str, ...]:
    """The configuration fields validated together with the field ``key`` sets."""
    head = key.split(".", 1)[0]
    return next((group for group in COUPLED_FIELDS if head in group), (head,))


def axis_groups(axes: Sequence[Axis]) -> list[list[int]]:
    """Indices of the axes that set fields of one section, merged until disjoint."""
    groups: list[tuple[set[int], set[str]]] = []
    for i, axis in enumerate(axes):
        fields = {f for key in axis.keys for f in section_of(key)}
        members = {i}
        for group in [g for g in groups if g[1] & fields]:
            groups.remove(group)
            members |= group[0]
            fields |= group[1]
        groups.append((members, fields))
    return sorted(sorted(m) for m, _ in groups)


def build_points(base: SimulationConfig, axes: Sequence[Axis],
                 progress: bool = False) -> tuple[Point, ...]:
    """Every run: the product of the axes, each configuration validated.

    Each group of axes that set fields validated together (:func:`axis_groups`) is
    validated over its own combinations; a run's configuration is then the base with each
    group's validated fields, so a 1000 x 1000 grid over two sections validates 2000
    configurations, not a million.

    Raises:
        ConfigError: too many runs, an invalid run configuration (naming the run), a q0 / dq0
            of the wrong length for the robot, or two runs with the same configuration.
    """
    from ..progress import ProgressBar
    from .runs import run_id

    sizes = [len(a.points) for a in axes]
    total = math.prod(sizes)
    _check_count(total)
    for i, axis in enumerate(axes):
        seen: dict[str, int] = {}
        for k, point in enumerate(axis.points):
            first = seen.setdefault(repr(point), k)
            if first != k:
                raise ConfigError(f"positions {first} and {k} of the axis are one value: runs "
                                  f"with the same configuration", f"axis[{i}]")
    groups = axis_groups(axes)
    strides = [math.prod(sizes[i + 1:]) for i in range(len(axes))]
    work = sum(math.prod(sizes[i] for i in g) for g in groups) + total
    bar = ProgressBar("validating the sweep", work, enabled=progress and total >= VALIDATION_BAR,
                      unit="run")
    done = 0
    validated: list[dict[tuple[int, ...], dict[str, Any]]] = []
    try:
        for group in groups:
            fields = {f for i in group for key in axes[i].keys for f in section_of(key)}
            table: dict[tuple[int, ...], dict[str, Any]] = {}
            for where in itertools.product(*(range(sizes[i]) for i in group)):
                values = _values([axes[i] for i in group], where)
                index = sum(strides[i] * w for i, w in zip(group, where))
                config = _resolve_run(base, values, index)
                table[where] = {f: config.__dict__[f] for f in fields}
                done += 1
                if done % 500 == 0:
                    bar(done)
            validated.append(table)
        points: list[Point] = []
        ids: dict[str, int] = {}
        for index, where in enumerate(itertools.product(*(range(n) for n in sizes))):
            config = copy.copy(base)
            for group, table in zip(groups, validated):
                config.__dict__.update(table[tuple(where[i] for i in group)])
            rid = run_id(config)
            if rid in ids:
                raise ConfigError(f"runs {ids[rid]} and {index} have the same configuration",
                                  "axis")
            ids[rid] = index
            points.append(Point(index, _values(axes, where), config, rid))
            if index % 500 == 0:
                bar(done + index)
    finally:
        bar.close()
    _check_sizes(points)
    return tuple(points)


def _values(axes: Sequence[Axis], where: Sequence[int]) -> dict[str, Any]:
    """The keys set by ``axes`` at positions ``where``."""
    return {k: v for axis, w in zip(axes, where) for k, v in zip(axis.keys, axis.points[w])}


def _resolve_run(base: SimulationConfig, values: Mapping[str, Any],
                 index: int) -> SimulationConfig:
    """``resolve(base, values)``, checking only the fields the values set and their sections
    (:meth:`SimulationConfig.updated`), naming the run in an error.
    """
    changes: dict[str, Any] = {}
    try:
        for key, value in values.items():
            head = key.split(".", 1)[0]
            if "." in key and head not in changes:
                changes[head] = getattr(base, head)
            set_key(changes, key, value)
        return base.updated(changes)
    except ArbitraryTimeError as exc:
        raise ConfigError(f"run {index} ({_describe(values)}): {exc}", "axis") from None


def check_blocks(points: Sequence[Point], keep: Sequence[str]) -> None:
    """Build every distinct set of blocks of the sweep once, before anything runs.

    A user function is imported and probed here (a failing one is refused now, not as every
    run failing), and every ``keep`` name must be an array those blocks record (an unknown
    one would make every resume redo every run).

    Raises:
        ConfigError: a block cannot be built (naming the run), or a kept name is not recorded.
    """
    from ..simulation import build_simulator, robot_from_config

    models: dict[tuple, Any] = {}
    built: set[tuple] = set()
    for p in points:
        c = p.config
        load = (c.robot, c.lock, c.gravity, c.strict, c.repair_inertia, c.package_dirs)
        key = (load, c.observer, c.controller, c.environment, c.reference,
               c.admittance_model, c.admittance,
               c.environment_params.get("function"), c.reference_params.get("function"))
        if key in built:
            continue
        built.add(key)
        try:
            if load not in models:
                models[load] = robot_from_config(c)
            simulator = build_simulator(c, models[load])
        except ArbitraryTimeError as exc:
            raise ConfigError(f"run {p.index} ({_describe(p.values)}): {exc}", "axis") \
                from None
        recorded = {"t", *simulator.recorded_names}
        unknown = sorted(set(keep) - recorded)
        if unknown:
            raise ConfigError(f"keep names {unknown}, which run {p.index} does not record; "
                              f"it records {', '.join(sorted(recorded))}", "sweep.keep")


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
