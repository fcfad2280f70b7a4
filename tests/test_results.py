"""Tests of SimulationResult: round trip, determinism, corruption detection and atomic saves."""

from __future__ import annotations

import errno
import hashlib
import io
import json
import os
import time
import warnings
import zipfile
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from arbitrary_time import files, results
from arbitrary_time.exceptions import (
    EXIT_BAD_INPUT,
    EXIT_IO,
    ConfigError,
    CorruptResultError,
    InputFileError,
    OutputError,
    ResultIOError,
)
from arbitrary_time.results import (
    METADATA_FILE,
    REQUIRED_KEYS,
    RESULT_FILE,
    STATUSES,
    SimulationResult,
)
from arbitrary_time.testing import SPECIAL_FILE_KINDS, make_special_file

N = 40
Variant = tuple[str, bytes, bytes]
UNPICKLED: list[int] = []


def _record_unpickle() -> int:
    """Mark that a pickle was executed (used as the payload of a malicious array)."""
    UNPICKLED.append(1)
    return 0


class _Canary:
    """An object whose unpickling calls :func:`_record_unpickle`."""

    def __reduce__(self) -> tuple[Callable[[], int], tuple[()]]:
        return _record_unpickle, ()


def _arrays() -> dict[str, np.ndarray]:
    """Return a recording with every required key, odd values and several dtypes."""
    rng = np.random.default_rng(7)
    arrays = {"t": np.arange(N) * 1e-3}
    for key in REQUIRED_KEYS[1:]:
        arrays[key] = rng.standard_normal((N, 2))
    arrays["q"][0] = [-0.0, 5e-324]
    arrays["tau"][0] = [np.finfo(float).max, np.finfo(float).min]
    arrays["step"] = np.arange(N, dtype=np.int64) + np.iinfo(np.int64).max - N
    arrays["saturated"] = rng.random((N, 2)) > 0.5
    arrays["s_f32"] = rng.standard_normal((N, 3)).astype(np.float32)
    arrays["empty_cols"] = np.zeros((N, 0))
    arrays["settling_time"] = np.array(0.0125)
    return arrays


def _metadata() -> dict[str, Any]:
    return {
        "config": {"controller": {"k": [1.5, 2.0], "mode": "admittance"}, "dt": 1e-3},
        "robot": {"source": "builtin:planar_2link", "sha256": "ab" * 32},
        "versions": {"numpy": np.__version__, "arbitrary_time": "0.1.0"},
        "seed": 7,
        "note": "μ-unicode",
    }


def _result(status: str = "completed") -> SimulationResult:
    return SimulationResult(_arrays(), _metadata(), status)


def _files(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir())}


@pytest.fixture
def saved(tmp_path: Path) -> Path:
    return _result().save(tmp_path / "run")


# --- construction and access ------------------------------------------------------------


def test_access() -> None:
    result = _result("diverged")
    assert result.status == "diverged"
    assert result.n_samples == N
    np.testing.assert_array_equal(result.t, _arrays()["t"])
    assert "q" in result and "nope" not in result
    assert set(result.keys()) == set(_arrays())
    assert result.metadata == _metadata()
    with pytest.raises(KeyError, match="available: .*tau_ext_hat"):
        result["nope"]
    assert "diverged" in repr(result)


def test_arrays_are_read_only_views_without_copy() -> None:
    q = np.ones((N, 2))
    result = SimulationResult({"t": np.arange(N, dtype=float), "q": q}, {})
    assert np.shares_memory(result["q"], q)
    assert q.flags.writeable, "the caller's own array is left writable"
    with pytest.raises(ValueError):
        result["q"][0, 0] = 2.0
    with pytest.raises(TypeError):
        result.arrays["q"] = q  # type: ignore[index]


def test_layout_is_normalized() -> None:
    strided = np.ones((N, 4))[:, ::2]
    swapped = np.arange(N, dtype=">f8")
    result = SimulationResult({"t": swapped, "q": strided}, {})
    assert result["q"].flags.c_contiguous and result.t.dtype == np.float64
    np.testing.assert_array_equal(result.t, np.arange(N))


def test_metadata_is_a_copy_in_json_form() -> None:
    result = _result()
    result.metadata["config"]["dt"] = 1.0
    assert result.metadata == _metadata()
    assert SimulationResult({}, {"k": (1, 2), 3: None}).metadata == {"k": [1, 2], "3": None}


@pytest.mark.parametrize("arrays, metadata, status", [
    ({"t": np.zeros(1)}, {}, "done"),
    ({"t": np.zeros(1)}, {}, None),
    ({"t": np.array([object()])}, {}, "completed"),
    ({"t": np.array(["a"])}, {}, "completed"),
    ({"t": np.zeros(1, complex)}, {}, "completed"),
    ({"t": np.zeros(1), "a/b": np.zeros(1)}, {}, "completed"),
    ({"t": np.zeros(1), "": np.zeros(1)}, {}, "completed"),
    ({"t": np.zeros(1)}, {"status": "x"}, "completed"),
    ({"t": np.zeros(1)}, {"arrays": {}}, "completed"),
    ({"t": np.zeros(1)}, {"x": object()}, "completed"),
    ({"t": np.zeros(1)}, {"x": float("nan")}, "completed"),
    ({"t": np.zeros(1)}, [("x", 1)], "completed"),
])
def test_constructor_refuses(arrays: dict, metadata: Any, status: Any) -> None:
    with pytest.raises(ConfigError):
        SimulationResult(arrays, metadata, status)


# --- save validation -------------------------------------------------------------------


def _replaced(**changes: Any) -> dict[str, np.ndarray]:
    arrays = _arrays()
    arrays.update(changes)
    return {k: v for k, v in arrays.items() if v is not None}


def _with_value(key: str, index: tuple[int, ...], value: float) -> dict[str, np.ndarray]:
    arrays = _arrays()
    arrays[key][index] = value
    return arrays


@pytest.mark.parametrize("arrays, message", [
    (_with_value("q", (3, 1), np.nan), r"'q' holds nan at index \(3, 1\)"),
    (_with_value("tau_ext_hat", (0, 0), np.inf), "'tau_ext_hat' holds inf"),
    (_with_value("t", (5,), -np.inf), "'t' holds -inf"),
    (_replaced(s_f32=np.full((N, 3), np.nan, np.float32)), "'s_f32' holds nan"),
    (_replaced(settling_time=np.array(np.nan)), "'settling_time' holds nan"),
    (_replaced(t=None), "'t'"),
    (_replaced(t=np.zeros((N, 1))), "'t'"),
    (_replaced(t=np.ones(N, bool)), "'t'"),
    (_replaced(t=np.r_[0.0, 1.0, 1.0, np.arange(3, N)]), r"t\[1\] = 1.0, t\[2\] = 1.0"),
    (_replaced(t=np.arange(N)[::-1].astype(float)), "not strictly increasing"),
    (_replaced(t=np.arange(N, dtype=np.uint64)[::-1].copy()), "not strictly increasing"),
    (_replaced(q=np.zeros((N - 1, 2))), "'q' has shape"),
    (_replaced(dq_r=np.zeros(N + 1)), "'dq_r' has shape"),
    (_replaced(tau=np.array(1.0)), "'tau' has shape"),
])
def test_save_refuses_invalid_content(tmp_path: Path, arrays: dict, message: str) -> None:
    result = SimulationResult(arrays, {})
    with pytest.raises(ConfigError, match=message):
        result.save(tmp_path / "run")
    assert not (tmp_path / "run").exists(), "nothing is written for an invalid result"


def test_required_keys_are_optional(tmp_path: Path) -> None:
    result = SimulationResult({"t": np.array([0.0]), "custom": np.zeros((3, 3))}, {})
    loaded = SimulationResult.load(result.save(tmp_path / "run"))
    assert loaded.n_samples == 1 and loaded["custom"].shape == (3, 3)


# --- round trip, format and determinism --------------------------------------------------


@pytest.mark.parametrize("status", STATUSES)
def test_round_trip_is_bit_exact(tmp_path: Path, status: str) -> None:
    original = _result(status)
    path = original.save(str(tmp_path / "deep" / "run"))
    assert path == tmp_path / "deep" / "run"
    loaded = SimulationResult.load(path)
    assert loaded.status == status
    assert loaded.metadata == _metadata()
    assert set(loaded.keys()) == set(original.keys())
    for key in original.keys():
        a, b = original[key], loaded[key]
        assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b), key
        assert a.tobytes() == b.tobytes(), key
        assert not b.flags.writeable, key


def test_file_format(saved: Path) -> None:
    assert set(_files(saved)) == {RESULT_FILE, METADATA_FILE, files.MANIFEST}
    text = (saved / METADATA_FILE).read_text()
    document = json.loads(text)
    assert text == json.dumps(document, indent=2, sort_keys=True) + "\n"
    payload = (saved / RESULT_FILE).read_bytes()
    assert document["result_sha256"] == hashlib.sha256(payload).hexdigest()
    assert (document["schema"], document["schema_version"]) == ("arbitrary-time/result", 2)
    assert document["status"] == "completed"
    assert document["arrays"]["q"] == {"shape": [N, 2], "dtype": "float64"}
    assert document["arrays"]["settling_time"] == {"shape": [], "dtype": "float64"}
    assert document["arrays"]["saturated"]["dtype"] == "bool"
    with np.load(saved / RESULT_FILE, allow_pickle=False) as npz:
        assert npz.files == sorted(_arrays())
        np.testing.assert_array_equal(npz["tau"], _arrays()["tau"])
    with zipfile.ZipFile(saved / RESULT_FILE) as archive:
        assert {i.compress_type for i in archive.infolist()} == {zipfile.ZIP_STORED}


def test_npz_bytes_equal_np_savez(saved: Path) -> None:
    arrays = _arrays()
    buffer = io.BytesIO()
    np.savez(buffer, **{key: arrays[key] for key in sorted(arrays)})
    assert (saved / RESULT_FILE).read_bytes() == buffer.getvalue()


def test_saves_are_deterministic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    first = _result().save(tmp_path / "a")
    reordered = dict(reversed(list(_arrays().items())))
    later = time.mktime((2033, 5, 17, 12, 30, 0, 0, 0, -1))
    with monkeypatch.context() as patch:
        patch.setattr(time, "time", lambda: later)
        second = SimulationResult(reordered, _metadata()).save(tmp_path / "b")
    assert _files(first) == _files(second)
    with zipfile.ZipFile(second / RESULT_FILE) as archive:
        assert {i.date_time for i in archive.infolist()} == {(1980, 1, 1, 0, 0, 0)}


def test_overwrite_replaces_an_earlier_result(saved: Path) -> None:
    SimulationResult({"t": np.array([0.0, 1.0])}, {"run": 2}, "interrupted").save(saved)
    loaded = SimulationResult.load(saved)
    assert (loaded.n_samples, loaded.metadata, loaded.status) == (2, {"run": 2}, "interrupted")
    assert set(_files(saved)) == {RESULT_FILE, METADATA_FILE, files.MANIFEST}


def test_stale_temporary_files_are_ignored(saved: Path) -> None:
    (saved / f".{RESULT_FILE}.crashed.tmp").write_bytes(b"half a file")
    assert SimulationResult.load(saved).n_samples == N


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 12), width=st.integers(0, 3),
       values=st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=36,
                       max_size=36),
       steps=st.lists(st.floats(1e-9, 1e3), min_size=12, max_size=12))
def test_round_trip_property(tmp_path_factory: pytest.TempPathFactory, n: int, width: int,
                             values: list[float], steps: list[float]) -> None:
    t = np.cumsum(steps[:n])
    assume((t[1:] > t[:-1]).all())
    q = np.resize(np.array(values), (n, width))
    original = SimulationResult({"t": t, "q": q, "tau": -q}, {"n": n})
    loaded = SimulationResult.load(original.save(tmp_path_factory.mktemp("prop")))
    for key in ("t", "q", "tau"):
        assert loaded[key].tobytes() == original[key].tobytes()
        assert loaded[key].shape == original[key].shape


# --- corrupted recordings ------------------------------------------------------------------


def _npz(arrays: dict[str, np.ndarray], compressed: bool = False) -> bytes:
    buffer = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buffer, **arrays)
    return buffer.getvalue()


def _json(document: dict[str, Any]) -> bytes:
    return json.dumps(document, indent=2, sort_keys=True).encode()


def _listed(document: dict[str, Any], payload: bytes,
            arrays: dict[str, np.ndarray] | None = None) -> tuple[bytes, bytes]:
    """Return (payload, metadata) with a recomputed checksum and, given arrays, listing."""
    document = json.loads(json.dumps(document))
    document["result_sha256"] = hashlib.sha256(payload).hexdigest()
    if arrays is not None:
        document["arrays"] = {k: {"shape": list(np.shape(v)), "dtype": np.asarray(v).dtype.name}
                              for k, v in arrays.items()}
    return payload, _json(document)


def _manual_zip(members: list[tuple[str, bytes]]) -> bytes:
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # duplicate names
        with zipfile.ZipFile(buffer, "w") as archive:
            for name, data in members:
                archive.writestr(name, data)
    return buffer.getvalue()


def _npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array(buffer, array, allow_pickle=True)
    return buffer.getvalue()


def _byte_variants(npz: bytes, meta: bytes) -> Iterator[Variant]:
    """Truncations, bit flips, random bytes and garbage in either file."""
    rng = np.random.default_rng(20240601)
    for offset in sorted(set(np.linspace(0, len(npz) - 1, 60).astype(int))):
        yield f"npz truncated at {offset}", npz[:offset], meta
    for position in sorted(rng.choice(len(npz), 100, replace=False)):
        flipped = bytearray(npz)
        flipped[position] ^= 1 << int(rng.integers(8))
        yield f"npz bit flip at {position}", bytes(flipped), meta
    for size in (1, 100, len(npz), 2 * len(npz)):
        yield f"npz random {size} bytes", rng.bytes(size), meta
    yield "npz zip magic then random", b"PK\x03\x04" + rng.bytes(500), meta
    yield "npz trailing byte", npz + b"\0", meta
    for offset in sorted(set(np.linspace(0, len(meta) - 2, 20).astype(int))):  # keep "}" out
        yield f"json truncated at {offset}", npz, meta[:offset]
    yield "json not utf-8", npz, b"\xff\xfe" + meta
    yield "json random bytes", npz, rng.bytes(300)
    yield "json deeply nested", npz, b"[" * 100_000
    yield "json NaN constant", npz, meta.replace(b'"seed": 7', b'"seed": NaN')
    yield "json top-level list", npz, b"[" + meta + b"]"


def _field_variants(document: dict[str, Any], npz: bytes) -> Iterator[Variant]:
    """metadata.json with a reserved field removed or given a wrong value."""
    bad_values = {
        "schema": ["arbitrary-time/other", None, 1],
        "schema_version": [0, 3, "1", 1.0, True, None],
        "status": ["done", "", "Completed", None, 3, ["completed"]],
        "result_sha256": [document["result_sha256"].upper(), document["result_sha256"][:-1],
                          "0" * 64, 123, None],
        "arrays": [[], "q", None, {}],
    }
    for field, values in bad_values.items():
        changed = {k: v for k, v in document.items() if k != field}
        yield f"json without {field}", npz, _json(changed)
        for value in values:
            yield f"json {field} = {value!r}", npz, _json({**document, field: value})


def _listing_variants(document: dict[str, Any], npz: bytes) -> Iterator[Variant]:
    """metadata.json whose array listing disagrees with result.npz."""
    listing = document["arrays"]
    other_dtype = {"float64": "float32", "float32": "float64", "int64": "int32",
                   "bool": "uint8"}

    def changed(key: str, entry: Any) -> bytes:
        return _json({**document, "arrays": {**listing, key: entry}})

    for key, entry in listing.items():
        without = {k: v for k, v in listing.items() if k != key}
        yield f"listing without {key}", npz, _json({**document, "arrays": without})
        shape = [entry["shape"][0] + 1, *entry["shape"][1:]] if entry["shape"] else [1]
        yield f"listing {key} shape {shape}", npz, changed(key, {**entry, "shape": shape})
        dtype = other_dtype[entry["dtype"]]
        yield f"listing {key} dtype {dtype}", npz, changed(key, {**entry, "dtype": dtype})
    q = listing["q"]
    for label, entry in [
        ("extra entry", None), ("shape negative", {**q, "shape": [-N, 2]}),
        ("shape string", {**q, "shape": "40,2"}), ("shape bool", {**q, "shape": [N, True]}),
        ("shape float", {**q, "shape": [float(N), 2]}), ("shape dropped", {**q, "shape": [N * 2]}),
        ("dtype object", {**q, "dtype": "object"}), ("dtype O", {**q, "dtype": "O"}),
        ("dtype <f8", {**q, "dtype": "<f8"}), ("dtype garbage", {**q, "dtype": "garbage"}),
        ("dtype int", {**q, "dtype": 8}), ("extra field", {**q, "order": "C"}),
        ("entry list", [[N, 2], "float64"]), ("entry missing dtype", {"shape": [N, 2]}),
    ]:
        if entry is None:
            yield "listing extra entry", npz, changed("ghost", q)
        else:
            yield f"listing q {label}", npz, changed("q", entry)


def _content_variants(document: dict[str, Any]) -> Iterator[Variant]:
    """result.npz rewritten with invalid content and a recomputed checksum (and listing)."""
    base = _arrays()

    def rewritten(label: str, listing_from_arrays: bool = True, **changes: Any) -> Variant:
        arrays = {k: v for k, v in {**base, **changes}.items() if v is not None}
        listed = arrays if listing_from_arrays else None
        return (label, *_listed(document, _npz(arrays), listed))

    t, q = base["t"], base["q"]
    yield rewritten("pickled object array for q", False,
                    q=np.array([_Canary()] * 2 * N, dtype=object).reshape(N, 2))
    yield rewritten("NaN in q", q=np.where(np.arange(N)[:, None] == 9, np.nan, q))
    yield rewritten("inf in tau", tau=np.full((N, 2), np.inf))
    yield rewritten("-inf in t", t=np.r_[-np.inf, t[1:]])
    yield rewritten("NaN in 0-d", settling_time=np.array(np.nan))
    yield rewritten("NaN in float32", s_f32=np.full((N, 3), np.nan, np.float32))
    yield rewritten("t swapped", t=np.r_[t[1], t[0], t[2:]])
    yield rewritten("t repeated", t=np.r_[t[:5], t[4:-1]])
    yield rewritten("t decreasing", t=t[::-1].copy())
    yield rewritten("t 2-D", t=t[:, None])
    yield rewritten("t missing", t=None)
    yield rewritten("t bool", t=np.ones(N, bool))
    yield rewritten("q short", q=q[:-1])
    yield rewritten("tau_ext_hat long", tau_ext_hat=np.zeros((N + 1, 2)))
    yield rewritten("dq 0-d", dq=np.array(0.0))
    yield rewritten("q big-endian", False, q=q.astype(">f8"))
    yield rewritten("q float32 listed float64", False, q=q.astype(np.float32))
    yield rewritten("extra member", False, extra=np.zeros(3))
    yield rewritten("member missing", False, tau=None)
    yield rewritten("member path traversal", False, **{"../evil": np.zeros(3)})
    yield "compressed members", *_listed(document, _npz(base, compressed=True), base)
    yield "bare .npy", *_listed(document, _npy(q), {"q": q})
    yield "empty zip", *_listed(document, _manual_zip([]), {})
    members = [(f"{k}.npy", _npy(v)) for k, v in sorted(base.items())]
    yield "text member", *_listed(document, _manual_zip(members + [("notes.txt", b"x")]))
    yield "duplicate member", *_listed(document, _manual_zip(members + members[:1]))
    header = _npy(q)[:-q.nbytes]
    for label, data in [("data short", header + q.tobytes()[:-8]),
                        ("data long", header + q.tobytes() + bytes(8)),
                        ("header only", header), ("bad magic", b"\x93NUMPZ" + _npy(q)[6:])]:
        others = [m for m in members if m[0] != "q.npy"]
        yield f"q {label}", *_listed(document, _manual_zip(others + [("q.npy", data)]))


def _corrupted_variants(directory: Path) -> list[Variant]:
    npz = (directory / RESULT_FILE).read_bytes()
    meta = (directory / METADATA_FILE).read_bytes()
    document = json.loads(meta)
    return [*_byte_variants(npz, meta), *_field_variants(document, npz),
            *_listing_variants(document, npz), *_content_variants(document)]


def test_every_corrupted_variant_is_refused(saved: Path, tmp_path: Path) -> None:
    variants = _corrupted_variants(saved)
    assert len({label for label, _, _ in variants}) == len(variants)
    target = tmp_path / "corrupt"
    target.mkdir()
    accepted, wrong = [], []
    for label, npz, meta in variants:
        (target / RESULT_FILE).write_bytes(npz)
        (target / METADATA_FILE).write_bytes(meta)
        try:
            SimulationResult.load(target)
        except CorruptResultError as exc:
            if RESULT_FILE not in str(exc) and METADATA_FILE not in str(exc):
                wrong.append(f"{label}: message names no file: {exc}")
        except Exception as exc:  # noqa: BLE001 - any other type is the failure under test
            wrong.append(f"{label}: {type(exc).__name__}: {exc}")
        else:
            accepted.append(label)
    assert not accepted, f"accepted: {accepted}"
    assert not wrong, "\n".join(wrong)
    assert len(variants) >= 200, len(variants)
    assert not UNPICKLED, "a pickle was executed"
    assert SimulationResult.load(saved).n_samples == N, "the pristine result still loads"


def test_pickle_is_refused_without_executing_it(saved: Path) -> None:
    document = json.loads((saved / METADATA_FILE).read_bytes())
    arrays = {**_arrays(), "q": np.array([_Canary()] * 2 * N, dtype=object).reshape(N, 2)}
    payload = _npz(arrays)
    np.load(io.BytesIO(payload), allow_pickle=True)["q"]
    assert UNPICKLED, "the canary does fire when unpickled"
    UNPICKLED.clear()
    for listing in (None, arrays):
        npz, meta = _listed(document, payload, listing)
        (saved / RESULT_FILE).write_bytes(npz)
        (saved / METADATA_FILE).write_bytes(meta)
        with pytest.raises(CorruptResultError, match="pickled|object") as info:
            SimulationResult.load(saved)
        assert "checksum" not in str(info.value)
    assert not UNPICKLED


def test_checksum_mismatch_message(saved: Path) -> None:
    payload = bytearray((saved / RESULT_FILE).read_bytes())
    payload[-1] ^= 0x01
    (saved / RESULT_FILE).write_bytes(bytes(payload))
    with pytest.raises(CorruptResultError, match="checksum mismatch") as info:
        SimulationResult.load(saved)
    assert str(saved / RESULT_FILE) in str(info.value)


@pytest.mark.parametrize("missing", [RESULT_FILE, METADATA_FILE])
def test_missing_file_is_corrupt(saved: Path, missing: str) -> None:
    (saved / missing).unlink()
    with pytest.raises(CorruptResultError, match="missing") as info:
        SimulationResult.load(saved)
    assert str(saved / missing) in str(info.value)


def test_raw_errors_are_chained(saved: Path) -> None:
    (saved / METADATA_FILE).write_bytes(b"{")
    with pytest.raises(CorruptResultError) as info:
        SimulationResult.load(saved)
    assert isinstance(info.value.__cause__, json.JSONDecodeError)


# --- file-system failures, signals and kills at every step of a save ------------------------


class _Killed(BaseException):
    """Stands for a signal or kill arriving at one point of a save."""


def _failing(original: Callable[..., Any], code: int, after: int = 0) -> Callable[..., Any]:
    """Return a wrapper of ``original`` whose call number ``after`` (from 0) raises OSError
    (once: the cleanup that follows, e.g. removing files, succeeds as it would on a full disk).
    """
    calls = []

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        calls.append(args)
        if len(calls) == after + 1:
            raise OSError(code, os.strerror(code))
        return original(*args, **kwargs)
    return wrapper


def _assert_intact(directory: Path, before: dict[str, bytes]) -> None:
    assert _files(directory) == before, "old files unchanged"
    assert SimulationResult.load(directory).metadata == _metadata()
    assert _leftovers(directory) == [], "no temporary files or folders left"


def _leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.parent.iterdir()
                  if p.name.startswith(f".{directory.name}.") and not p.name.endswith(".lock"))


def _second_result() -> SimulationResult:
    return SimulationResult({"t": np.array([0.0, 1.0])}, {"run": 2})


# every OS call a save makes on its way to the switch, and the switch itself
SAVE_STEPS = [("open", 0), ("open", 1), ("open", 2), ("open", 3), ("open", 4), ("write", 0),
              ("write", 1), ("write", 2), ("fsync", 0), ("fsync", 3), ("fsync", 4),
              ("fsync", 1), ("fsync", 2), ("rename", 0), ("rename", 1),
              ("_exchange", 0)]


@pytest.mark.parametrize("target, code, after", [
    ("fsync", errno.ENOSPC, 0),   # disk full while flushing result.npz
    ("fsync", errno.ENOSPC, 1),   # ... or metadata.json, after result.npz was staged
    ("fsync", errno.EIO, 0),
    ("write", errno.ENOSPC, 1),
    ("open", errno.EROFS, 2),     # opens 0 and 1: the lock file and the old manifest
])
def test_failed_save_leaves_earlier_result_intact(saved: Path, monkeypatch: pytest.MonkeyPatch,
                                                  target: str, code: int, after: int) -> None:
    before = _files(saved)
    monkeypatch.setattr(os, target, _failing(getattr(os, target), code, after))
    with pytest.raises(ResultIOError, match=os.strerror(code)) as info:
        _second_result().save(saved)
    monkeypatch.undo()
    assert info.value.exit_code == EXIT_IO
    assert str(saved) in str(info.value)
    assert isinstance(info.value.__cause__, OSError)
    _assert_intact(saved, before)


def _kill_at(monkeypatch: pytest.MonkeyPatch, name: str, after: int) -> None:
    """Raise _Killed at call number ``after`` of os.<name> (or files.<name>) and skip every
    cleanup, as a kill -9 would.
    """
    owner = files if name.startswith("_") else os
    original = getattr(owner, name)
    calls = []

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        calls.append(args)
        if len(calls) > after:
            raise _Killed(name)
        return original(*args, **kwargs)
    monkeypatch.setattr(owner, name, wrapper)
    monkeypatch.setattr(files.shutil, "rmtree", lambda *a, **k: None)


@pytest.mark.parametrize("exchange", [True, False], ids=["exchange", "two-renames"])
@pytest.mark.parametrize("name, after", SAVE_STEPS)
def test_kill_at_each_step_leaves_old_or_new_complete(saved: Path, monkeypatch: pytest.MonkeyPatch,
                                                      name: str, after: int,
                                                      exchange: bool) -> None:
    """A kill anywhere in a save leaves the complete old or complete new result, the loader
    finds it, and the next save removes what the killed one left.
    """
    if not exchange:
        monkeypatch.setattr(files, "_exchange", lambda a, b: False)
    before = _files(saved)
    with monkeypatch.context() as patch:
        _kill_at(patch, name, after)
        try:
            _second_result().save(saved)
        except _Killed:
            pass
    loaded = SimulationResult.load(saved)
    assert loaded.metadata in (_metadata(), {"run": 2})
    if loaded.metadata == _metadata():
        assert _files(files.resolve_published(saved)) == before
    third = SimulationResult({"t": np.array([0.0, 1.0, 2.0])}, {"run": 3})
    third.save(saved)
    assert SimulationResult.load(saved).metadata == {"run": 3}
    assert set(_files(saved)) == {RESULT_FILE, METADATA_FILE, files.MANIFEST}
    assert _leftovers(saved) == []


def test_kill_9_during_saves_never_loses_the_result(tmp_path: Path) -> None:
    """A real process saving in a loop, killed with SIGKILL at random moments."""
    import signal
    import subprocess
    import sys

    out = tmp_path / "run"
    _result().save(out)
    script = (f"import numpy as np\nfrom arbitrary_time.results import SimulationResult\n"
              f"r = SimulationResult({{'t': np.arange(20000.0)}}, {{'run': 2}})\n"
              f"print('ready', flush=True)\nwhile True:\n    r.save({str(out)!r})\n")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)}
    rng = np.random.default_rng(0)
    for _ in range(6):
        proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, env=env)
        assert proc.stdout.readline() == b"ready\n"
        time.sleep(float(rng.uniform(0.0, 0.2)))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
        assert SimulationResult.load(out).metadata in (_metadata(), {"run": 2})
    SimulationResult({"t": np.array([0.0, 1.0])}, {"run": 3}).save(out)
    assert _leftovers(out) == []


def test_unwritable_directory(saved: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    before = _files(saved)

    def refuse(*args: Any, **kwargs: Any) -> Any:
        raise PermissionError(errno.EACCES, "Permission denied", str(saved))

    monkeypatch.setattr(files.tempfile, "mkdtemp", refuse)
    with pytest.raises(ResultIOError, match="Permission denied"):
        _second_result().save(saved)
    monkeypatch.undo()
    _assert_intact(saved, before)


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root ignores chmod")
def test_read_only_directory(saved: Path) -> None:
    before = _files(saved)
    saved.parent.chmod(0o500)
    try:
        with pytest.raises(ResultIOError):
            _second_result().save(saved)
    finally:
        saved.parent.chmod(0o700)
    _assert_intact(saved, before)


@pytest.mark.parametrize("relative", ["file", "file/sub"])
def test_save_onto_a_file(tmp_path: Path, relative: str) -> None:
    (tmp_path / "file").write_bytes(b"keep me")
    with pytest.raises((ResultIOError, OutputError)) as info:
        _result().save(tmp_path / relative)
    assert str(tmp_path / "file") in str(info.value)
    assert (tmp_path / "file").read_bytes() == b"keep me"
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != ".file.lock") == ["file"]


def test_save_never_swaps_away_a_folder_with_other_files(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="notes.txt"):
        _result().save(tmp_path)
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_concurrent_save_is_refused(saved: Path) -> None:
    before = _files(saved)
    with files.output_lock(saved):  # held by this process: a second process is refused
        import subprocess
        import sys

        script = ("import numpy as np, sys\nfrom arbitrary_time.results import SimulationResult"
                  "\nfrom arbitrary_time.exceptions import OutputLocked\ntry:\n"
                  f"    SimulationResult({{'t': np.arange(2.0)}}, {{}}).save({str(saved)!r})\n"
                  "except OutputLocked as e:\n    print(e.exit_code, e.what)\n")
        env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)}
        done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                              env=env, timeout=60, check=True)
    assert done.stdout.startswith(f"{EXIT_IO} another run is writing"), done.stdout
    assert _files(saved) == before


def test_load_refuses_missing_and_special_paths(tmp_path: Path, saved: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(InputFileError, match="not found") as info:
        SimulationResult.load(tmp_path / "absent")
    assert info.value.exit_code == EXIT_BAD_INPUT
    (tmp_path / "file").write_bytes(b"")
    with pytest.raises(InputFileError, match="not a folder"):
        SimulationResult.load(tmp_path / "file")
    monkeypatch.setattr(os, "read", _failing(os.read, errno.EIO))
    with pytest.raises(CorruptResultError, match=os.strerror(errno.EIO)) as info:
        SimulationResult.load(saved)
    assert str(saved / METADATA_FILE) in str(info.value)


@pytest.mark.parametrize("name", [RESULT_FILE, METADATA_FILE])
@pytest.mark.parametrize("kind", [*SPECIAL_FILE_KINDS, "huge"])
def test_special_files_in_a_result_are_refused(saved: Path, name: str, kind: str,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """A FIFO never blocks, /dev/zero is never read, a folder or loop is bad input (3)."""
    path = saved / name
    path.unlink()
    make_special_file(path, kind)
    if kind == "huge":
        monkeypatch.setattr(results, "MAX_RESULT_BYTES", 2**30)
    with pytest.raises(CorruptResultError) as info:
        SimulationResult.load(saved)
    assert info.value.exit_code == EXIT_BAD_INPUT
    assert str(path) in str(info.value)


def test_version_1_recordings_still_load_and_newer_ones_are_refused(saved: Path) -> None:
    """Schema 2 renamed a configuration key only; the arrays of a version 1 file are read as
    they are. A version this code does not know is refused, saying it is newer.
    """
    document = json.loads((saved / METADATA_FILE).read_text())
    (saved / METADATA_FILE).write_text(json.dumps({**document, "schema_version": 1}))
    old = SimulationResult.load(saved)
    assert set(old.keys()) >= set(REQUIRED_KEYS)
    (saved / METADATA_FILE).write_text(json.dumps({**document, "schema_version": 3}))
    with pytest.raises(CorruptResultError, match="newer"):
        SimulationResult.load(saved)
