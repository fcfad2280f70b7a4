"""Sweeps: spec parsing and validation, run ids, resume, failure outcomes, signals, executors."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from arbitrary_time.cli import main
from arbitrary_time.config import SimulationConfig
from arbitrary_time.exceptions import EXIT_BAD_INPUT, EXIT_OK, ConfigError, WorkerLost
from arbitrary_time.model import load_robot
from arbitrary_time.results import SimulationResult
from arbitrary_time.sweep import (
    PoolExecutor,
    RunTask,
    SerialExecutor,
    execute_run,
    executors,
    load_spec,
    parse_spec,
    run_id,
    run_sweep,
)
from arbitrary_time.sweep.executors import heartbeat, make_executor
from arbitrary_time.sweep.runs import OUTCOME_FILE
from arbitrary_time.sweep.spec import unit_samples
from arbitrary_time.sweep.summary import write_parquet

ROOT = Path(__file__).resolve().parent.parent
BASE = {"robot": "twolink", "reference": "paper", "duration": 0.05,
        "environment": "joint_spring", "environment_params": {"sign": "paper"}}
KEEP = ["t", "e1", "s_ec", "tau", "tau_ext", "tau_ext_hat"]


def spec_of(*axes, keep=KEEP, base=None, seed=0):
    return parse_spec({"sweep": {"seed": seed, "keep": keep}, "base": dict(base or BASE),
                       "axis": list(axes)})


def write_spec(path: Path, body: str) -> Path:
    path.write_text(body)
    return path


TINY = """
[sweep]
keep = ["t", "e1", "s_ec", "tau", "tau_ext", "tau_ext_hat"]
[base]
robot = "twolink"
reference = "paper"
duration = {duration}
environment = "joint_spring"
environment_params = {{ sign = "paper" }}
[[axis]]
key = "controller_params.T_ec1"
values = {values}
"""


# --------------------------------------------------------------------------------------------
def test_grid_is_the_product_of_axes_and_sets_dotted_keys():
    spec = spec_of({"key": "controller_params.T_ec1", "values": [0.5, 1.0]},
                   {"key": "observer_params.rate_source",
                    "values": ["backward_difference", "sliding_mode"]},
                   {"key": "initial_offset", "linspace": [0.1, 0.3, 3]})
    assert len(spec.points) == 12
    seen = {(p.config.controller_params["T_ec1"], p.config.observer_params["rate_source"],
             p.config.initial_offset) for p in spec.points}
    assert len(seen) == 12
    assert {round(x, 12) for _, _, x in seen} == {0.1, 0.2, 0.3}
    # the base's own nested table survives a dotted key into another table
    assert all(p.config.environment_params["sign"] == "paper" for p in spec.points)


def test_zipped_keys_move_together():
    spec = spec_of({"keys": ["controller_params.T_ec1", "controller_params.T_ec2"],
                    "values": [[0.5, 0.6], [1.0, 1.1]]})
    assert [(p.config.controller_params["T_ec1"], p.config.controller_params["T_ec2"])
            for p in spec.points] == [(0.5, 0.6), (1.0, 1.1)]


def test_uniform_q0_draws_what_rng_uniform_draws_within_joint_limits():
    spec = spec_of({"sample": "uniform", "samples": 20, "seed": 5,
                    "ranges": {"q0": "joint_limits"}})
    model = load_robot("twolink")
    rng = np.random.default_rng(5)
    expected = [model.random_configuration(rng) for _ in range(20)]
    got = np.array([p.config.q0 for p in spec.points])
    assert np.array_equal(got, np.array(expected))  # the paper's generator, bit for bit


def test_latin_hypercube_has_one_point_per_stratum():
    u = unit_samples("latin_hypercube", 50, 3, seed=1)
    for col in u.T:
        assert sorted(np.floor(col * 50).astype(int)) == list(range(50))
    spec = spec_of({"sample": "latin_hypercube", "samples": 8,
                    "ranges": {"controller_params.T_ec2": [0.5, 2.5],
                               "dq0": [[-1.0, -2.0], [1.0, 2.0]]}})
    t = np.array([p.config.controller_params["T_ec2"] for p in spec.points])
    assert np.all((t >= 0.5) & (t < 2.5))
    assert sorted(np.floor((t - 0.5) / 2.0 * 8).astype(int)) == list(range(8))
    dq = np.array([p.config.dq0 for p in spec.points])
    assert np.all(np.abs(dq[:, 1]) <= 2.0) and np.all(np.abs(dq[:, 0]) <= 1.0)


def test_same_seed_same_runs_other_seed_other_runs():
    axis = {"sample": "uniform", "samples": 4, "ranges": {"q0": "joint_limits"}}
    a, b = spec_of(axis, seed=1), spec_of(axis, seed=1)
    c = spec_of(axis, seed=2)
    ids = [[run_id(p.config) for p in s.points] for s in (a, b, c)]
    assert ids[0] == ids[1] and not set(ids[0]) & set(ids[2])


@pytest.mark.parametrize("axis, message", [
    ({"key": "controller_params.T_ecc", "values": [1.0]}, "T_ecc"),
    ({"key": "nonsense.x", "values": [1.0]}, "unknown configuration key 'nonsense.x'"),
    ({"key": "controller_params.T_ec1", "values": [-1.0]}, "T_ec1"),
    ({"key": "duration.x", "values": [1.0]}, "not a table"),
    ({"key": "q0", "values": [[0.1, 0.2, 0.3]]}, "q0 of 2"),
    ({"key": "seed", "values": [1, 1]}, "same configuration"),
    ({"key": "seed", "values": []}, "non-empty"),
    ({"key": "seed"}, "exactly one of"),
    ({"sample": "sobol", "samples": 3, "ranges": {"seed": [0, 1]}}, "sobol"),
    ({"sample": "uniform", "samples": 0, "ranges": {"duration": [0.1, 1]}}, "samples"),
    ({"sample": "uniform", "samples": 2, "ranges": {"duration": [1, 0.1]}}, "low <= high"),
    ({"sample": "uniform", "samples": 2, "ranges": {"duration": "joint_limits"}}, "q0 only"),
    ({"key": "duration", "linspace": [0.1, 0.2]}, "linspace"),
])
def test_bad_axes_are_refused_before_anything_runs(axis, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("(", r"\(")):
        spec_of(axis)


def test_key_set_by_two_axes_and_unknown_tables_are_refused():
    with pytest.raises(ConfigError, match="set by axis"):
        spec_of({"key": "seed", "values": [1]}, {"key": "seed", "values": [2]})
    with pytest.raises(ConfigError, match="top-level"):
        parse_spec({"base": BASE, "axes": []})
    with pytest.raises(ConfigError, match="unknown configuration key"):
        parse_spec({"base": {**BASE, "durtion": 1.0}})


def test_cli_bad_spec_is_exit_3_one_line(tmp_path, capsys):
    spec = write_spec(tmp_path / "s.toml", TINY.format(duration=0.05, values="[-1.0]"))
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.startswith("error:") and "T_ec1" in err and "Traceback" not in err
    broken = write_spec(tmp_path / "b.toml", "[base\n")
    assert main(["sweep", str(broken), "--out", str(tmp_path / "o")]) == EXIT_BAD_INPUT
    assert not (tmp_path / "o").exists()


def test_base_may_be_a_run_config_file(tmp_path):
    (tmp_path / "run.toml").write_text('robot = "twolink"\nduration = 0.05\n'
                                       '[controller_params]\nT_ec2 = 1.5\n')
    spec = write_spec(tmp_path / "s.toml", 'base = "run.toml"\n[[axis]]\nkey = "seed"\n'
                                           'values = [1, 2]\n')
    loaded = load_spec(spec)
    assert [p.config.seed for p in loaded.points] == [1, 2]
    assert loaded.points[0].config.controller_params["T_ec2"] == 1.5


# --------------------------------------------------------------------------------------------
def test_run_id_is_stable_and_depends_on_every_value():
    a = SimulationConfig.from_mapping(BASE)
    b = SimulationConfig.from_mapping(dict(reversed(list(BASE.items()))))
    assert run_id(a) == run_id(b)
    assert len(run_id(a)) == 16 and int(run_id(a), 16) >= 0
    assert run_id(a) != run_id(a.replace(seed=1))
    assert run_id(a) != run_id(a.replace(controller_params={"T_ec1": 1.0}))


def test_work_function_records_divergence_and_failure_as_outcomes():
    ok = SimulationConfig.from_mapping(BASE)
    diverging = ok.replace(q0=(1e11, 0.0))
    failing = ok.replace(reference="csv", reference_params={"path": "/nonexistent.csv"})
    outs = [execute_run(RunTask(run_id(c), i, {}, c.to_dict(), tuple(KEEP)))
            for i, c in enumerate((ok, diverging, failing))]
    assert [o.status for o in outs] == ["completed", "diverged", "failed"]
    params = outs[0].metadata["controller"]["params"]
    assert outs[0].metrics["e1"]["bound_s"] == params["T_ec1"] + params["T_ec2"]
    assert sorted(outs[0].arrays) == sorted(KEEP)
    assert "diverged" in outs[1].error and outs[1].arrays is not None
    assert outs[2].arrays is None and outs[2].error


def test_sweep_stores_resumes_and_redoes_broken_runs(tmp_path):
    spec = spec_of({"key": "q0", "values": [[0.3, 0.2], [1e11, 0.0], [0.1, -0.2]]})
    out = tmp_path / "sw"
    first = run_sweep(spec, out, SerialExecutor(), progress=False)
    assert (first.executed, first.skipped, first.failed) == (3, 0, 1)
    ids = [r["run_id"] for r in first.records]
    for rid in ids:
        assert json.loads((out / "runs" / rid / OUTCOME_FILE).read_text())["run_id"] == rid
    loaded = SimulationResult.load(out / "runs" / ids[0])
    assert sorted(loaded.keys()) == sorted(KEEP)
    with open(out / "summary.csv") as fh:
        table = list(csv.DictReader(fh))
    assert [r["status"] for r in table] == ["completed", "diverged", "completed"]
    assert table[0]["q0[0]"] == "0.3" and table[1]["error"]
    parquet = pyarrow_parquet().read_table(out / "summary.parquet").to_pylist()
    assert [r["status"] for r in parquet] == ["completed", "diverged", "completed"]
    assert parquet[0]["q0[0]"] == 0.3 and parquet[1]["error"] == table[1]["error"]

    # resume: nothing to do
    again = run_sweep(spec, out, SerialExecutor(), progress=False)
    assert (again.executed, again.skipped) == (0, 3)
    # a bit-flipped result, a half-written folder and a missing run are redone
    npz = out / "runs" / ids[0] / "result.npz"
    data = bytearray(npz.read_bytes())
    data[-100] ^= 0xFF
    npz.write_bytes(bytes(data))
    (out / "runs" / ids[2] / OUTCOME_FILE).unlink()
    leftover = out / "runs" / f".{ids[2]}.new-killed"  # what a killed publish leaves
    leftover.mkdir()
    (leftover / "result.npz").write_bytes(b"half")
    redo = run_sweep(spec, out, SerialExecutor(), progress=False)
    assert (redo.executed, redo.skipped) == (2, 1)
    assert not leftover.exists()
    SimulationResult.load(out / "runs" / ids[0])
    # the diverged run stays an outcome unless asked to retry it
    retry = run_sweep(spec, out, SerialExecutor(), progress=False, retry_failed=True)
    assert (retry.executed, retry.skipped) == (1, 2)


def pyarrow_parquet():
    """pyarrow's Parquet module (the test extra installs it, so that CI writes Parquet)."""
    return pytest.importorskip("pyarrow.parquet")


def test_parquet_keeps_types_and_writes_mixed_columns_as_text(tmp_path):
    pq = pyarrow_parquet()
    table = [{"index": 0, "x": 0.5, "source": "levant", "mixed": "urdf", "ok": True},
             {"index": 1, "x": None, "source": "oracle", "mixed": 2.5, "ok": False}]
    write_parquet(table, tmp_path / "t.parquet")
    back = pq.read_table(tmp_path / "t.parquet").to_pylist()
    assert back == [{**table[0]}, {**table[1], "mixed": "2.5"}]


def test_pool_gives_the_same_results_as_one_process(tmp_path):
    spec = spec_of({"key": "controller_params.T_ec1", "values": [0.5, 1.0, 1.5]})
    a = run_sweep(spec, tmp_path / "a", SerialExecutor(), progress=False)
    with PoolExecutor(2) as pool:
        b = run_sweep(spec, tmp_path / "b", pool, progress=False)
    assert [r["run_id"] for r in a.records] == [r["run_id"] for r in b.records]
    for ra, rb in zip(a.records, b.records):
        assert ra["metrics"] == rb["metrics"]
        npz = [(d / "runs" / ra["run_id"] / "result.npz").read_bytes()
               for d in (tmp_path / "a", tmp_path / "b")]
        assert npz[0] == npz[1]


def test_executors_tick_while_results_are_awaited(monkeypatch):
    monkeypatch.setattr(executors, "POLL_INTERVAL", 0.05)
    ticks: list[int] = []
    with PoolExecutor(2) as pool:  # 0.5 s of waiting at a 0.05 s poll: about 10 ticks
        assert list(pool.imap(time.sleep, [0.5, 0.5], tick=lambda: ticks.append(1))) == [
            None, None]
    assert len(ticks) >= 3

    def beating(n: int) -> int:  # in-process work calls heartbeat() now and then
        for _ in range(n):
            time.sleep(0.02)
            heartbeat()
        return n

    ticks.clear()
    assert list(SerialExecutor().imap(beating, [10], tick=lambda: ticks.append(1))) == [10]
    assert len(ticks) >= 2
    ticks.clear()
    heartbeat()  # outside SerialExecutor.imap: nothing to tick
    assert list(SerialExecutor().imap(beating, [3])) == [3] and not ticks


def _die_or_sleep(seconds: float) -> float:
    """A task that kills its own worker (as the OOM killer would) when given a negative time."""
    if seconds < 0:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(seconds)
    return seconds


def test_a_killed_pool_worker_stops_the_job_instead_of_hanging(monkeypatch):
    monkeypatch.setattr(executors, "POLL_INTERVAL", 0.05)
    start = time.monotonic()
    with pytest.raises(WorkerLost, match="killed by signal 9"):
        with PoolExecutor(2) as pool:
            list(pool.imap(_die_or_sleep, [0.2, -1.0, 0.2]))
    assert time.monotonic() - start < 30  # multiprocessing alone would wait forever


def test_local_executors_run_the_initializer_once_per_process():
    calls: list[str] = []
    assert isinstance(make_executor(1, initializer=calls.append, initargs=("x",)),
                      SerialExecutor)
    assert calls == ["x"]
    counter = executors.process_context().Value("q", 0)
    with make_executor(2, initializer=_count_worker, initargs=(counter,)) as pool:
        assert isinstance(pool, PoolExecutor)
        assert sorted(pool.imap(_worker_count, range(4))) == [2] * 4  # both workers started
    with pytest.raises(ConfigError, match="expected >= 1"):
        make_executor(0)
    with pytest.raises(ValueError, match="local executor"):
        make_executor(dask="local", initializer=calls.append)


_COUNTER = None


def _count_worker(counter) -> None:
    global _COUNTER
    _COUNTER = counter
    with counter.get_lock():
        counter.value += 1


def _worker_count(_task: int) -> int:
    deadline = time.monotonic() + 30
    while _COUNTER.value < 2 and time.monotonic() < deadline:  # the other worker's start
        time.sleep(0.01)
    return _COUNTER.value


def test_grid_sweep_writes_figures_and_dry_run_counts(tmp_path, capsys):
    spec = write_spec(tmp_path / "s.toml", TINY.format(duration=0.05, values="[0.5, 1.0]"))
    code = main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--dry-run"])
    out = capsys.readouterr().out
    assert code == EXIT_OK and "2 runs (0 already stored" in out and "µs per control step" in out
    assert not (tmp_path / "o" / "runs").exists()
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "1",
                 "--quiet"]) == EXIT_OK
    assert (tmp_path / "o" / "grid.png").stat().st_size > 0
    assert "2 runs" in capsys.readouterr().out
    main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--dry-run"])
    assert "2 already stored" in capsys.readouterr().out


def test_sigterm_stops_the_sweep_and_keeps_finished_runs(tmp_path):
    values = "[" + ", ".join(f"{0.5 + 0.05 * i:.2f}" for i in range(12)) + "]"
    spec = write_spec(tmp_path / "s.toml", TINY.format(duration=0.5, values=values))
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "arbitrary_time", "sweep", str(spec), "--out", str(out),
           "--workers", "2", "--quiet"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        done = [d for d in (out / "runs").glob("*") if (d / OUTCOME_FILE).exists()] \
            if (out / "runs").exists() else []
        if len(done) >= 2 or proc.poll() is not None:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "SIGTERM" in err and "resume" in err and "Traceback" not in err
    kept = [d.name for d in (out / "runs").iterdir() if not d.name.startswith(".")]
    assert 2 <= len(kept) < 12
    for rid in kept:
        SimulationResult.load(out / "runs" / rid)  # every kept run is complete
    with open(out / "summary.csv") as fh:
        assert len(list(csv.DictReader(fh))) == len(kept)
    again = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert f"{len(kept)} already done" in again.stdout


def test_dask_local_cluster_runs_the_same_work(tmp_path):
    pytest.importorskip("distributed", reason="Dask distributed is not installed "
                                              "(pip install '.[cluster]')")
    from arbitrary_time.sweep import DaskExecutor

    spec = spec_of({"key": "controller_params.T_ec1", "values": [0.5, 1.0, 1.5]})
    a = run_sweep(spec, tmp_path / "a", SerialExecutor(), progress=False)
    with DaskExecutor("local", workers=2) as executor:
        assert executor.workers == 2 and "127.0.0.1" in executor.description
        b = run_sweep(spec, tmp_path / "b", executor, progress=False)
        ticks: list[int] = []
        assert list(executor.imap(time.sleep, [1.5], tick=lambda: ticks.append(1))) == [None]
    assert b.executed == 3 and ticks  # 1.5 s of waiting at a 0.5 s poll
    for ra, rb in zip(a.records, b.records):
        assert ra["run_id"] == rb["run_id"] and ra["metrics"] == rb["metrics"]


def test_dask_bad_address_is_a_config_error():
    pytest.importorskip("distributed", reason="Dask distributed is not installed")
    from arbitrary_time.sweep import DaskExecutor

    with pytest.raises(ConfigError, match="tcp://host:port"):
        DaskExecutor("localhost:1")
