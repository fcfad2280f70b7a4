"""SimulationResult: the recorded signals of one simulation run and their on-disk format.

A saved result is a directory holding two files:

``result.npz``
    The arrays in NumPy's ``.npz`` format (uncompressed, one ``<key>.npy`` member per array,
    in sorted key order, fixed zip timestamps, no pickled objects). The bytes are identical to
    those ``np.savez`` writes, and equal arrays always give byte-identical files.
``metadata.json``
    The caller's metadata plus ``schema``, ``schema_version``, ``status``, ``result_sha256``
    (the SHA-256 of the exact bytes of ``result.npz``) and ``arrays`` (each key's shape and
    dtype), written with ``indent=2, sort_keys=True``.

The folder is written as one unit (:func:`arbitrary_time.files.publish_directory`): both
files, plus any the caller adds (the CLI adds ``config.toml`` and ``summary.json``), go into a
fresh hidden sibling folder that then replaces the target in one atomic rename, so a failure,
signal or kill at any point leaves either the complete earlier result or the complete new one.
Files are read through :func:`arbitrary_time.files.read_bytes_bounded` (regular files only,
size-bounded). ``load`` verifies the checksum, the
listing and the content, so a truncated, altered or mismatched pair of files raises
:class:`~arbitrary_time.exceptions.CorruptResultError` and never yields wrong arrays.
``metadata.json`` itself carries no checksum: an edit that leaves it valid (a user field, or
another valid ``status``) is not detected.
"""

from __future__ import annotations

import copy
import hashlib
import io
import json
import math
import re
import struct
import zipfile
from pathlib import Path
from types import MappingProxyType
from typing import Any, KeysView, Mapping

import numpy as np

from .exceptions import ArbitraryTimeError, ConfigError, CorruptResultError, InputFileError
from .files import (
    output_lock,
    path_problem,
    publish_directory,
    read_bytes_bounded,
    resolve_published,
)

STATUSES = ("completed", "diverged", "interrupted", "terminated")
REQUIRED_KEYS = ("t", "q", "dq", "q_d", "q_r", "dq_r", "tau", "tau_ext", "tau_ext_hat")

SCHEMA = "arbitrary-time/result"
#: 2: one name per quantity in the configuration (computed-torque PD's velocity gain is ``kv``,
#: it was ``kd``, the admittance stiffness's name); the recorded arrays are unchanged, so
#: version 1 recordings still load (their ``config`` keeps the old key).
SCHEMA_VERSION = 2
READABLE_SCHEMA_VERSIONS = (1, 2)
RESULT_FILE = "result.npz"
METADATA_FILE = "metadata.json"
RUN_FILES = frozenset({RESULT_FILE, METADATA_FILE, "config.toml", "summary.json"})
MAX_METADATA_BYTES = 64 * 2**20
MAX_RESULT_BYTES = 4 * 2**30

_RESERVED_FIELDS = ("schema", "schema_version", "status", "result_sha256", "arrays")
_DTYPE_KINDS = "biuf"
_DTYPE_NAMES = frozenset(np.dtype(code).name
                         for code in "?" + np.typecodes["AllInteger"] + np.typecodes["Float"])
_KEY_PATTERN = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*")
_SHA256_PATTERN = re.compile(r"[0-9a-f]{64}")
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)
_HEADER_READERS = {
    (1, 0): np.lib.format.read_array_header_1_0,
    (2, 0): np.lib.format.read_array_header_2_0,
}
# Exceptions zipfile and numpy raise on malformed in-memory archives (no file system involved).
_ARCHIVE_ERRORS = (zipfile.BadZipFile, EOFError, OSError, ValueError, NotImplementedError,
                   RuntimeError, struct.error, OverflowError)


class SimulationResult:
    """The recorded output of a simulation: named arrays, metadata and how the run ended.

    Time series share their first axis with ``t`` (``len(t)`` samples). Arrays are held as
    read-only views of the arrays given (no copy when they are already C-contiguous with
    native byte order), so later writes by the caller through its own references stay
    visible; do not reuse a buffer after handing it over.

    Args:
        arrays: named bool, integer or float arrays; keys match ``[A-Za-z_][A-Za-z0-9_.-]*``.
        metadata: JSON-serializable mapping (configuration, robot source and checksum,
            versions, seed, ...). It is stored in its JSON form, so tuples become lists.
            It may not use the field names the file format reserves.
        status: how the run ended, one of :data:`STATUSES`.

    Raises:
        ConfigError: an invalid status, key, dtype or metadata.
    """

    def __init__(self, arrays: Mapping[str, np.ndarray], metadata: Mapping[str, Any],
                 status: str = "completed") -> None:
        if status not in STATUSES:
            raise ConfigError(f"status {status!r} is not one of {', '.join(STATUSES)}", "status")
        self._status = status
        self._metadata = _json_form(metadata)
        self._arrays = {key: _read_only(key, value) for key, value in arrays.items()}

    @property
    def arrays(self) -> Mapping[str, np.ndarray]:
        """Read-only mapping from key to read-only array."""
        return MappingProxyType(self._arrays)

    @property
    def metadata(self) -> dict[str, Any]:
        """A deep copy of the metadata (without the fields the file format adds)."""
        return copy.deepcopy(self._metadata)

    @property
    def status(self) -> str:
        """How the run ended, one of :data:`STATUSES`."""
        return self._status

    @property
    def t(self) -> np.ndarray:
        """Sample times [s], shape (n_samples,)."""
        return self["t"]

    @property
    def n_samples(self) -> int:
        """Number of recorded samples, ``len(t)``."""
        return int(self.t.shape[0])

    @property
    def t_end(self) -> float:
        """The simulated time the run reached [s]: control steps completed × control period
        (1.0 for a completed 1 s run). Samples are taken at the start of their step, so the
        last one, ``t[-1]``, lies one recording interval before it.
        """
        steps, h = self.metadata.get("steps_completed"), self.metadata.get("control_period")
        if isinstance(steps, int) and isinstance(h, (int, float)):
            return float(steps * h)
        return float(self.t[-1]) if self.n_samples else 0.0  # a recording without them

    def __getitem__(self, key: str) -> np.ndarray:
        """Return the array named ``key``.

        Raises:
            KeyError: no such array; the message lists the available keys.
        """
        try:
            return self._arrays[key]
        except KeyError:
            available = ", ".join(sorted(self._arrays)) or "none"
            raise KeyError(f"no array {key!r} in this result; available: {available}") from None

    def __getattr__(self, name: str) -> np.ndarray:
        """Return a recorded signal by attribute, e.g. ``result.q``, ``result.tau_ext_hat``.

        Raises:
            AttributeError: no such signal; the message lists the recorded ones.
        """
        if name.startswith("_"):
            raise AttributeError(name)
        arrays = self.__dict__.get("_arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(f"{type(self).__name__} has no signal or attribute {name!r}; "
                             f"recorded signals: {', '.join(sorted(arrays)) or 'none'}")

    def __dir__(self) -> list[str]:
        return sorted(set(super().__dir__()) | set(self.__dict__.get("_arrays", {})))

    @property
    def signals(self) -> dict[str, dict[str, Any]]:
        """Column labels, units and a description of each signal (from the metadata).

        ``{name: {"columns": [...], "units": [...], "description": str}}``; joint-space signals
        are labelled by joint name. Empty for results saved without this information.
        """
        return copy.deepcopy(self._metadata.get("signals", {}))

    def _series(self) -> list[str]:
        """Names of the time series (first axis = samples), ``t`` first."""
        n = self.n_samples
        names = [k for k, a in self._arrays.items() if a.ndim and a.shape[0] == n and k != "t"]
        return ["t", *names]

    def columns(self) -> dict[str, tuple[str, str]]:
        """Every flat column (``t``, ``q.joint1``, ...) and its (signal, unit), ``t`` first."""
        from .signal_info import column_names

        info = self._metadata.get("signals", {})
        out: dict[str, tuple[str, str]] = {}
        for name in self._series():
            array = self._arrays[name]
            width = 1 if array.ndim == 1 else int(np.prod(array.shape[1:]))
            units = info.get(name, {}).get("units", [])
            units = units if len(units) == width else [""] * width
            for column, unit in zip(column_names(name, info.get(name), width), units):
                out[column] = (name, unit)
        return out

    def table(self) -> tuple[list[str], np.ndarray]:
        """(column names, (n_samples, n_columns) array) of every time series, ``t`` first."""
        n = self.n_samples
        blocks = [self._arrays[k].reshape(n, math.prod(self._arrays[k].shape[1:])).astype(float)
                  for k in self._series()]
        return list(self.columns()), np.concatenate(blocks, axis=1)

    def to_pandas(self) -> Any:
        """The time series as a ``pandas.DataFrame`` indexed by ``t`` [s].

        Columns are ``q.<joint>``, ``tau_ext_hat.<joint>``, ``f_ext.x`` ...; ``df.attrs["units"]``
        maps each column to its unit and ``df.attrs["metadata"]`` holds the run's metadata.

        Raises:
            ConfigError: pandas is not installed (it is optional: ``pip install pandas``).
        """
        try:
            import pandas as pd
        except ImportError:
            raise ConfigError("to_pandas() needs pandas, which is optional and not installed; "
                              "pip install pandas (or use atc-sim export DIR --csv)",
                              "to_pandas") from None
        names, data = self.table()
        units = self.columns()
        frame = pd.DataFrame(data[:, 1:], columns=names[1:],
                             index=pd.Index(data[:, 0], name="t"))
        frame.attrs["units"] = {c: units[c][1] for c in names}
        frame.attrs["metadata"] = self.metadata
        return frame

    def plot(self, name: str = "convergence") -> Any:
        """One standard figure of ``atc-sim plot`` as a ``matplotlib.figure.Figure``.

        Args:
            name: ``"convergence"`` (‖e1‖, ‖s_ec‖ and the force error on log axes with their
                bands and bounds), ``"tracking"``, ``"force"``, ``"torque"`` or ``"gain"``.

        Raises:
            ConfigError: an unknown name or a run without the signals the figure needs.
        """
        from .plotting import figure

        return figure(self, name)

    def __contains__(self, key: object) -> bool:
        """Return whether an array named ``key`` is recorded."""
        return key in self._arrays

    def keys(self) -> KeysView[str]:
        """Return the array names, in the order they were given."""
        return self._arrays.keys()

    def __repr__(self) -> str:
        """Return a short summary: status and array names."""
        return f"SimulationResult(status={self._status!r}, keys={sorted(self._arrays)})"

    def save(self, directory: str | Path, extra: Mapping[str, bytes] | None = None) -> Path:
        """Make ``directory`` hold ``result.npz``, ``metadata.json`` and ``extra``, as one unit.

        An earlier result in ``directory`` is replaced only once every new file is on disk,
        in one rename; until then the folder holds the complete earlier result.

        Args:
            directory: target folder (created if needed); it may hold only an earlier run's
                files.
            extra: more files to write in the same unit, {file name: bytes}.

        Returns:
            The directory as a Path.

        Raises:
            ConfigError: the arrays are not a valid recording (non-finite values, missing or
                non-increasing ``t``, time series of the wrong length); nothing is written.
            OutputError: the folder holds files that are not a run's, or is not a folder.
            OutputLocked: another process is writing the folder.
            ResultIOError: the file system refused (read-only, full, path is a file, ...).
        """
        directory = Path(directory)
        contents = {**self.files(str(directory)), **dict(extra or {})}
        with output_lock(directory):
            publish_directory(directory, contents, replaceable=RUN_FILES)
        return directory

    def files(self, where: str = "result") -> dict[str, bytes]:
        """The bytes of ``result.npz`` and ``metadata.json``, as :meth:`save` writes them.

        Raises:
            ConfigError: the arrays are not a valid recording (see :meth:`save`).
        """
        _check_content(self._arrays, ConfigError, where)
        payload = _npz_bytes(self._arrays)
        header = self._metadata_document(hashlib.sha256(payload).hexdigest())
        return {RESULT_FILE: payload, METADATA_FILE: header}

    @classmethod
    def load(cls, directory: str | Path) -> SimulationResult:
        """Read and verify a result written by :meth:`save`.

        Args:
            directory: the result directory.

        Returns:
            The result, with read-only arrays.

        Raises:
            CorruptResultError: a file is missing, truncated, altered, of another schema or
                holds pickled objects or invalid content; the message names the file.
            InputFileError: the folder is missing or not a folder.
        """
        directory = resolve_published(Path(directory))
        if not directory.is_dir():
            exists = directory.exists()  # a file, FIFO, device: not a folder
            raise InputFileError("the result folder is not a folder" if exists else
                                 path_problem(directory, "the result folder"), str(directory))
        json_path, npz_path = directory / METADATA_FILE, directory / RESULT_FILE
        document = _parse_metadata(_read_file(json_path, MAX_METADATA_BYTES),
                                   str(json_path))
        listing = _parse_listing(document["arrays"], str(json_path))
        payload = _read_file(npz_path, MAX_RESULT_BYTES)
        if hashlib.sha256(payload).hexdigest() != document["result_sha256"]:
            raise CorruptResultError(
                f"checksum mismatch: the file is not the one {METADATA_FILE} describes",
                str(npz_path))
        arrays = _parse_npz(payload, listing, str(npz_path))
        _check_content(arrays, CorruptResultError, str(npz_path))
        metadata = {k: v for k, v in document.items() if k not in _RESERVED_FIELDS}
        return cls(arrays, metadata, document["status"])

    def _metadata_document(self, checksum: str) -> bytes:
        """Return the bytes of metadata.json for a result.npz with SHA-256 ``checksum``."""
        document = {
            **self._metadata,
            "schema": SCHEMA,
            "schema_version": SCHEMA_VERSION,
            "status": self._status,
            "result_sha256": checksum,
            "arrays": {key: {"shape": list(a.shape), "dtype": a.dtype.name}
                       for key, a in sorted(self._arrays.items())},
        }
        return (json.dumps(document, indent=2, sort_keys=True, allow_nan=False) + "\n").encode()


def _json_form(metadata: Mapping[str, Any]) -> dict[str, Any]:
    """Return ``metadata`` as it reads back from JSON, refusing reserved or unencodable fields."""
    if not isinstance(metadata, Mapping):
        raise ConfigError(f"metadata must be a mapping, not {type(metadata).__name__}", "metadata")
    clash = sorted(set(_RESERVED_FIELDS) & set(metadata))
    if clash:
        raise ConfigError(f"metadata may not use the reserved fields {clash}", "metadata")
    try:
        text = json.dumps(dict(metadata), allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"metadata is not JSON-serializable: {exc}", "metadata") from exc
    return json.loads(text)


def _read_only(key: str, value: Any) -> np.ndarray:
    """Return a read-only, C-contiguous, native-byte-order view of ``value``."""
    if not isinstance(key, str) or not _KEY_PATTERN.fullmatch(key):
        raise ConfigError(f"array name {key!r} must match {_KEY_PATTERN.pattern}", "arrays")
    array = np.asarray(value)
    if array.dtype.kind not in _DTYPE_KINDS:
        raise ConfigError(
            f"array {key!r} has dtype {array.dtype}; only bool, integer and float are recorded",
            "arrays")
    if not array.dtype.isnative:
        array = array.astype(array.dtype.newbyteorder("="))
    view = np.ascontiguousarray(array).view() if array.ndim else array.view()
    view.flags.writeable = False
    return view


def _check_content(arrays: Mapping[str, np.ndarray], error: type[ArbitraryTimeError],
                   where: str) -> None:
    """Raise ``error`` unless the arrays are finite, ``t`` increases and time series fit ``t``."""
    for key, array in sorted(arrays.items()):
        if array.dtype.kind == "f" and not np.isfinite(array).all():
            index = tuple(int(i) for i in np.argwhere(~np.isfinite(array))[0])
            raise error(f"array {key!r} holds {array[index]} at index {index}; a result must "
                        f"be finite", where)
    t = arrays.get("t")
    if t is None or t.ndim != 1 or t.dtype.kind not in "iuf":
        raise error("a 1-D numeric array 't' of sample times is required", where)
    increasing = t[1:] > t[:-1]
    if not increasing.all():
        step = int(np.argmin(increasing))
        raise error(f"'t' is not strictly increasing: t[{step}] = {t[step]}, "
                    f"t[{step + 1}] = {t[step + 1]}", where)
    for key in REQUIRED_KEYS:
        if key in arrays and (arrays[key].ndim == 0 or arrays[key].shape[0] != t.shape[0]):
            raise error(f"time series {key!r} has shape {arrays[key].shape}; its first axis "
                        f"must have the {t.shape[0]} samples of 't'", where)


def _npz_bytes(arrays: Mapping[str, np.ndarray]) -> bytes:
    """Return the uncompressed .npz bytes ``np.savez`` writes, members in sorted key order."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_STORED) as archive:
        for key in sorted(arrays):
            info = zipfile.ZipInfo(f"{key}.npy", date_time=_ZIP_DATE)
            with archive.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, arrays[key], allow_pickle=False)
    return buffer.getvalue()


def _read_file(path: Path, limit: int) -> bytes:
    """The bytes of one file of a result; missing, special or oversized files are corruption."""
    if not path.exists() and not path.is_symlink():
        raise CorruptResultError("file is missing; the result is incomplete", str(path))
    return read_bytes_bounded(path, limit, path.name, CorruptResultError)


def _reject_constant(name: str) -> Any:
    """Refuse the non-standard JSON constants NaN and Infinity."""
    raise ValueError(f"non-standard JSON constant {name}")


def _parse_metadata(raw: bytes, where: str) -> dict[str, Any]:
    """Return the metadata.json document after checking the fields the format adds."""
    try:
        document = json.loads(raw.decode("utf-8"), parse_constant=_reject_constant)
    except (ValueError, RecursionError) as exc:
        raise CorruptResultError(f"not valid JSON: {exc}", where) from exc
    if not isinstance(document, dict):
        raise CorruptResultError("the top level is not a JSON object", where)
    missing = [name for name in _RESERVED_FIELDS if name not in document]
    if missing:
        raise CorruptResultError(f"fields {missing} are missing", where)
    if document["schema"] != SCHEMA:
        raise CorruptResultError(f"schema {document['schema']!r} is not {SCHEMA!r}", where)
    version = document["schema_version"]
    if type(version) is not int or version not in READABLE_SCHEMA_VERSIONS:
        newer = type(version) is int and version > SCHEMA_VERSION
        raise CorruptResultError(
            f"unsupported schema_version {version!r}"
            + (" (written by a newer arbitrary-time)" if newer else "")
            + f"; this version reads {', '.join(map(str, READABLE_SCHEMA_VERSIONS))}", where)
    if not isinstance(document["status"], str) or document["status"] not in STATUSES:
        raise CorruptResultError(f"status {document['status']!r} is not one of {STATUSES}", where)
    checksum = document["result_sha256"]
    if not isinstance(checksum, str) or not _SHA256_PATTERN.fullmatch(checksum):
        raise CorruptResultError(f"result_sha256 {checksum!r} is not a SHA-256 hex digest", where)
    return document


def _parse_listing(listing: Any, where: str) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Return {key: (shape, dtype)} from the ``arrays`` field of metadata.json."""
    if not isinstance(listing, dict):
        raise CorruptResultError("field 'arrays' is not an object", where)
    return {key: _parse_entry(key, entry, where) for key, entry in listing.items()}


def _parse_entry(key: str, entry: Any, where: str) -> tuple[tuple[int, ...], np.dtype]:
    """Return (shape, dtype) of one listing entry ``{"shape": [...], "dtype": "..."}``."""
    if not isinstance(entry, dict) or set(entry) != {"shape", "dtype"}:
        raise CorruptResultError(f"listing of {key!r} is not {{'shape', 'dtype'}}", where)
    shape, name = entry["shape"], entry["dtype"]
    if not isinstance(shape, list) or not all(type(n) is int and n >= 0 for n in shape):
        raise CorruptResultError(f"listed shape of {key!r} is invalid: {shape!r}", where)
    if name not in _DTYPE_NAMES:
        raise CorruptResultError(f"listed dtype of {key!r} is not allowed: {name!r}", where)
    return tuple(shape), np.dtype(name)


def _parse_npz(payload: bytes, listing: Mapping[str, tuple[tuple[int, ...], np.dtype]],
               where: str) -> dict[str, np.ndarray]:
    """Return the arrays of the .npz ``payload`` after checking them against ``listing``."""
    try:
        with zipfile.ZipFile(io.BytesIO(payload)) as archive:
            members = _members(archive, len(payload), where)
            if set(members) != set(listing):
                raise CorruptResultError(
                    f"arrays differ from the {METADATA_FILE} listing: unlisted "
                    f"{sorted(set(members) - set(listing))}, missing "
                    f"{sorted(set(listing) - set(members))}", where)
            return {key: _read_member(archive, members[key], key, *listing[key], where)
                    for key in sorted(members)}
    except _ARCHIVE_ERRORS as exc:
        raise CorruptResultError(f"not a valid .npz archive: {exc}", where) from exc


def _members(archive: zipfile.ZipFile, size: int, where: str) -> dict[str, zipfile.ZipInfo]:
    """Return {key: member} for the stored ``<key>.npy`` members of an archive of ``size`` bytes.

    Anything else is refused: other names, duplicates, compression, or declared sizes that
    do not fit in the archive.
    """
    members: dict[str, zipfile.ZipInfo] = {}
    for info in archive.infolist():
        key = info.filename.removesuffix(".npy")
        if not info.filename.endswith(".npy") or not _KEY_PATTERN.fullmatch(key):
            raise CorruptResultError(f"unexpected member {info.filename!r}", where)
        if key in members:
            raise CorruptResultError(f"member {info.filename!r} appears twice", where)
        if info.compress_type != zipfile.ZIP_STORED:
            raise CorruptResultError(f"member {info.filename!r} is compressed", where)
        if info.file_size != info.compress_size or info.header_offset + info.file_size > size:
            raise CorruptResultError(f"member {info.filename!r} declares an impossible size",
                                     where)
        members[key] = info
    return members


def _read_member(archive: zipfile.ZipFile, info: zipfile.ZipInfo, key: str,
                 shape: tuple[int, ...], dtype: np.dtype, where: str) -> np.ndarray:
    """Check a member's .npy header against the listing, then return its array.

    The header is checked first, so objects are never unpickled and no more memory is
    allocated than the archive's own size.
    """
    with archive.open(info) as member:
        version = np.lib.format.read_magic(member)
        if version not in _HEADER_READERS:
            raise CorruptResultError(f"array {key!r} has unsupported .npy version {version}",
                                     where)
        found_shape, _, found_dtype = _HEADER_READERS[version](member)
        data_size = info.file_size - member.tell()
    if found_dtype.hasobject:
        raise CorruptResultError(f"array {key!r} holds pickled Python objects; refused", where)
    if found_shape != shape or found_dtype != dtype:
        raise CorruptResultError(
            f"array {key!r} is {found_dtype.str} {found_shape} but {METADATA_FILE} lists "
            f"{dtype.name} {shape}", where)
    if data_size != math.prod(shape) * dtype.itemsize:
        raise CorruptResultError(f"array {key!r} has {data_size} data bytes, expected "
                                 f"{math.prod(shape) * dtype.itemsize}", where)
    with archive.open(info) as member:
        return np.lib.format.read_array(member, allow_pickle=False)


def load_result(directory: str | Path) -> SimulationResult:
    """A run saved by ``atc-sim run`` or :meth:`SimulationResult.save`, verified
    (:meth:`SimulationResult.load`; ``at.load_result("atc-out/panda")``).
    """
    return SimulationResult.load(directory)
