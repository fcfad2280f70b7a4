"""The newer commands (sweep, certify, study, export, plot) held to the toolkit's contract:
bounded reads of regular files only, output folders that are refused unless they are the
command's own, configurations that never import code by themselves, resumes that trust only
checksummed results, sizes checked before allocation, bounded waits on the network, zero-sample
results, and bad arguments, signals, full or read-only disks for every command.
"""

from __future__ import annotations

import ast
import contextlib
import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from arbitrary_time.cli import main
from arbitrary_time.config import SimulationConfig
from arbitrary_time.exceptions import (
    EXIT_BAD_INPUT,
    EXIT_IO,
    EXIT_OK,
    EXIT_TERMINATED,
    ConfigError,
    OutputError,
    OutputLocked,
    SimulationDiverged,
)
from arbitrary_time.results import SimulationResult
from arbitrary_time.simulation import simulate
from arbitrary_time.sweep import SerialExecutor, parse_spec, run_sweep
from arbitrary_time.sweep import spec as spec_module
from arbitrary_time.sweep.certify import shipped_spec
from arbitrary_time.sweep.runs import OUTCOME_FILE
from arbitrary_time.testing import SPECIAL_FILE_KINDS, make_special_file

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "arbitrary_time"
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
BASE = {"robot": "twolink", "reference": "paper", "duration": 0.03,
        "environment": "joint_spring", "environment_params": {"sign": "paper"}}
SPEC = """
[sweep]
keep = ["t", "e1", "s_ec"]
[base]
robot = "twolink"
reference = "paper"
duration = {duration}
environment = "joint_spring"
environment_params = {{ sign = "paper" }}
{extra}
[[axis]]
key = "controller_params.T_ec1"
values = {values}
"""


def spec_file(path: Path, values="[0.5, 1.0]", duration=0.03, extra="") -> Path:
    path.write_text(SPEC.format(values=values, duration=duration, extra=extra))
    return path


def function_spec(path: Path, function: str) -> Path:
    """A two-run spec whose environment is the user function ``function``."""
    text = SPEC.format(values="[0.5, 1.0]", duration=0.01, extra="")
    path.write_text(text.replace('environment = "joint_spring"', 'environment = "function"')
                    .replace('{ sign = "paper" }', f'{{ function = "{function}" }}'))
    return path


def cli(args: list[str], capsys) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err: str) -> bool:
    lines = [line for line in err.splitlines() if line.strip()]
    return bool(lines) and lines[-1].startswith("error:") and "internal error" not in err \
        and "Traceback" not in err


# --- 1. every file read goes through files.read_bytes_bounded -----------------------------------
READ_METHODS = {"read_bytes", "read_text", "open"}
READ_FUNCTIONS = {"open", "io.open", "os.open", "codecs.open", "os.read", "mmap.mmap",
                  "json.load", "tomllib.load", "pickle.load", "marshal.load", "np.load",
                  "numpy.load", "np.loadtxt", "np.genfromtxt", "np.fromfile", "np.memmap",
                  "shutil.copy", "shutil.copy2", "shutil.copyfile", "shutil.copyfileobj",
                  "ET.parse", "ElementTree.parse", "pd.read_csv", "pd.read_parquet"}
# (module, enclosing function, call): why it is not a file read
ALLOWED_READS = {
    ("results.py", "_npz_bytes", "archive.open"):
        "writes a member of a zip archive held in memory (io.BytesIO)",
    ("results.py", "_read_member", "archive.open"):
        "reads a member of a zip archive whose bytes read_bytes_bounded already read",
    ("recording.py", "_from_csv", "np.loadtxt"):
        "parses text that read_text_bounded already read (io.StringIO)",
}


def _dotted(node: ast.AST) -> str:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return f"{_dotted(node.value)}.{node.attr}"
    return "?"


def file_reads(path: Path) -> list[tuple[str, str, str, int]]:
    """(module, enclosing function, callee, line) of every call that may read a file."""
    tree = ast.parse(path.read_text(), str(path))
    found = []

    def visit(node: ast.AST, function: str) -> None:
        for child in ast.iter_child_nodes(node):
            name = child.name if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) \
                else function
            if isinstance(child, ast.Attribute) and child.attr in ("read_bytes", "read_text"):
                found.append((path.name, function, _dotted(child), child.lineno))
            if isinstance(child, ast.Call):
                callee = _dotted(child.func)
                method = isinstance(child.func, ast.Attribute) and \
                    child.func.attr in READ_METHODS - {"read_bytes", "read_text"}
                if callee in READ_FUNCTIONS or method:
                    found.append((path.name, function, callee, child.lineno))
            visit(child, name)

    visit(tree, "<module>")
    return found


def test_no_module_outside_files_py_reads_a_file_another_way():
    reads = [r for p in sorted(PACKAGE.rglob("*.py")) if p.name != "files.py"
             for r in file_reads(p)]
    unexplained = [r for r in reads if r[:3] not in ALLOWED_READS]
    assert not unexplained, ("read these through files.read_bytes_bounded (or explain them in "
                             f"ALLOWED_READS): {unexplained}")
    stale = set(ALLOWED_READS) - {r[:3] for r in reads}
    assert not stale, f"ALLOWED_READS entries that no longer match anything: {stale}"


def test_the_scan_sees_every_form_of_read(tmp_path):
    sample = tmp_path / "sample.py"
    sample.write_text("import json, numpy as np\nfrom pathlib import Path\n"
                      "def f(p):\n    Path(p).read_bytes()\n    open(p)\n    json.load(p)\n"
                      "    np.load(p)\n    p.open()\n    g = Path.read_text\n")
    assert [r[2] for r in file_reads(sample)] == ["?.read_bytes", "open", "json.load",
                                                   "np.load", "p.open", "Path.read_text"]


@pytest.mark.parametrize("kind", list(SPECIAL_FILE_KINDS) + ["huge"])
@pytest.mark.parametrize("command", [["sweep", "{path}", "--out", "{out}"],
                                     ["sweep", "{path}", "--out", "{out}", "--dry-run"],
                                     ["certify", "--spec", "{path}", "--out", "{out}"],
                                     ["certify", "--spec", "{path}", "--samples", "2",
                                      "--out", "{out}"]])
def test_special_spec_files_are_refused_at_once(tmp_path, kind, command, capsys):
    path = make_special_file(tmp_path / "spec.toml", kind)
    args = [a.format(path=path, out=tmp_path / "o") for a in command]
    start = time.monotonic()
    code, _, err = cli([*args, "--quiet"], capsys)
    assert code == EXIT_BAD_INPUT and one_error_line(err), err
    assert time.monotonic() - start < 20, "a FIFO or /dev/zero must never be read"
    assert not (tmp_path / "o").exists()


def test_a_spec_over_the_size_limit_is_refused(tmp_path, capsys):
    path = spec_file(tmp_path / "big.toml")
    with path.open("a") as f:
        f.write("#" * 2**21 + "\n")  # 2 MiB of comment, above the 1 MiB limit
    code, _, err = cli(["sweep", str(path), "--out", str(tmp_path / "o"), "--dry-run"], capsys)
    assert code == EXIT_BAD_INPUT and "larger than the limit" in err


@pytest.mark.parametrize("kind", SPECIAL_FILE_KINDS)
def test_a_special_outcome_file_makes_the_run_redone_without_hanging(tmp_path, kind, capsys):
    spec = spec_file(tmp_path / "s.toml")
    out = tmp_path / "o"
    assert cli(["sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet"],
               capsys)[0] == EXIT_OK
    victim = next((out / "runs").iterdir()) / OUTCOME_FILE
    victim.unlink()
    make_special_file(victim, kind)
    start = time.monotonic()
    code, text, err = cli(["sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet"],
                          capsys)
    assert time.monotonic() - start < 60
    assert code == EXIT_IO or (code == EXIT_OK and "1 already done" in text), err


# --- 2. sweep folders are marked, locked and refused when they are not the sweep's --------------
@pytest.mark.parametrize("foreign", ["summary.csv", "spec.toml", "grid.png", "runs/x/y.txt",
                                     "notes.txt"])
def test_sweep_refuses_a_folder_that_is_not_a_sweeps(tmp_path, foreign, capsys):
    out = tmp_path / "mine"
    (out / foreign).parent.mkdir(parents=True, exist_ok=True)
    (out / foreign).write_text("my own file")
    code, _, err = cli(["sweep", str(spec_file(tmp_path / "s.toml")), "--out", str(out),
                        "--workers", "1", "--quiet"], capsys)
    assert code == EXIT_IO and "not a sweep's" in err, err
    assert (out / foreign).read_text() == "my own file"
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()) == \
        [foreign]


def test_two_different_sweeps_into_one_folder_the_second_is_refused(tmp_path, capsys):
    out = tmp_path / "o"
    first = spec_file(tmp_path / "a.toml", "[0.5, 1.0]")
    second = spec_file(tmp_path / "b.toml", "[1.5, 2.0]")
    args = ["--out", str(out), "--workers", "1", "--quiet"]
    assert cli(["sweep", str(first), *args], capsys)[0] == EXIT_OK
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    code, _, err = cli(["sweep", str(second), *args], capsys)
    assert code == EXIT_IO and "another sweep" in err
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert cli(["sweep", str(first), *args], capsys)[0] == EXIT_OK  # its own folder resumes


def test_a_reduced_certificate_shares_the_full_ones_folder(tmp_path, capsys):
    spec = tmp_path / "c.toml"
    spec.write_text(shipped_spec("twolink").read_text().replace("duration = 4.0",
                                                                "duration = 0.05"))
    args = ["certify", "--spec", str(spec), "--out", str(tmp_path / "c"), "--workers", "1",
            "--quiet", "--samples"]
    assert cli([*args, "1"], capsys)[0] == EXIT_OK
    code, text, err = cli([*args, "2"], capsys)
    assert code == EXIT_OK and "1 stored earlier" in text, err


def test_a_published_folder_of_another_kind_is_never_replaced(tmp_path):
    from arbitrary_time.files import staged_directory
    from arbitrary_time.study import study_files

    run = tmp_path / "run"
    assert main(["run", "--robot", "twolink", "--duration", "0.02", "--quiet", "--out",
                 str(run)]) == EXIT_OK
    with pytest.raises(OutputError, match="not a run's"):
        with staged_directory(run, study_files()) as stage:  # what `study --out run` does
            (stage / "study.csv").write_text("x")
    assert SimulationResult.load(run).n_samples > 0
    study = tmp_path / "study"
    with staged_directory(study, study_files()) as stage:
        for name in ("study.csv", "study.json", "report.md"):
            (stage / name).write_text("x")
    result = SimulationResult.load(run)
    with pytest.raises(OutputError):  # what `run --out study` does
        result.save(study)
    assert (study / "study.csv").read_text() == "x"


def test_a_sweep_holds_its_folder_locked(tmp_path):
    import fcntl

    out = tmp_path / "o"
    lock = os.open(tmp_path / ".o.lock", os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as another sweep would
        spec = parse_spec({"base": BASE, "axis": [{"key": "controller_params.T_ec1",
                                                   "values": [1.0]}]})
        with pytest.raises(OutputLocked):
            run_sweep(spec, out, SerialExecutor(), progress=False)
        assert not out.exists()
    finally:
        os.close(lock)


# --- 3. a configuration file never imports code by itself ---------------------------------------
EVIL = "import pathlib\npathlib.Path({marker!r}).write_text('ran')\n" \
       "def f(t, q, dq):\n    return [0.0] * len(dq)\n"


@pytest.fixture
def evil_folder(tmp_path) -> tuple[Path, Path]:
    """A downloaded run folder: config.toml naming evil:f, evil.py beside it."""
    marker = tmp_path / "IMPORTED"
    folder = tmp_path / "download"
    folder.mkdir()
    (folder / "evil.py").write_text(EVIL.format(marker=str(marker)))
    (folder / "config.toml").write_text('robot = "twolink"\nduration = 0.01\n'
                                        'environment = "function"\n[environment_params]\n'
                                        'function = "evil:f"\n')
    return folder, marker


@pytest.mark.parametrize("allow", [[], ["--allow-functions"]])
def test_python_m_in_a_folder_never_imports_its_files(evil_folder, allow):
    folder, marker = evil_folder
    proc = subprocess.run([sys.executable, "-m", "arbitrary_time", "run", "--config",
                           "config.toml", "--quiet", "--out", "o", *allow], cwd=folder,
                          env=ENV, capture_output=True, text=True, timeout=300)
    assert proc.returncode == EXIT_BAD_INPUT, proc.stderr
    assert not marker.exists(), "a module of the working folder was imported"
    assert ("--allow-functions" in proc.stderr) == (not allow), proc.stderr
    assert "evil:f" in proc.stderr and one_error_line(proc.stderr)


def test_functions_run_only_when_allowed(evil_folder, capsys, monkeypatch):
    folder, marker = evil_folder
    monkeypatch.syspath_prepend(str(folder))  # the user's own PYTHONPATH choice
    args = ["run", "--config", str(folder / "config.toml"), "--quiet", "--out",
            str(folder / "o")]
    code, _, err = cli(args, capsys)
    assert code == EXIT_BAD_INPUT and "--allow-functions" in err and not marker.exists()
    for forms in (["--env-param", "function=evil:f"],):  # a flag is a file's equal
        code, _, err = cli(["run", "--robot", "twolink", "--duration", "0.01", "--quiet",
                            "--environment", "function", *forms, "--out",
                            str(folder / "o")], capsys)
        assert code == EXIT_BAD_INPUT and not marker.exists()
    spec = function_spec(folder / "spec.toml", "evil:f")
    code, _, err = cli(["sweep", str(spec), "--out", str(folder / "s"), "--dry-run"], capsys)
    assert code == EXIT_BAD_INPUT and "--allow-functions" in err and not marker.exists()
    config = SimulationConfig(duration=0.01, environment="function",
                              environment_params={"function": "evil:f"})
    from arbitrary_time.user_functions import allow_imports

    with pytest.raises(ConfigError, match="allow_imports"):
        simulate(config)
    assert not marker.exists()
    assert cli([*args, "--allow-functions"], capsys)[0] == EXIT_OK and marker.exists()
    with allow_imports():
        assert simulate(config).n_samples > 0


def test_readme_says_a_function_entry_runs_code():
    text = (ROOT / "README.md").read_text()
    assert "--allow-functions" in text and re.search(r"runs? (Python )?code", text)


# --- 4. resume trusts only the checksummed result -----------------------------------------------
def _outcomes(out: Path) -> list[Path]:
    return sorted((out / "runs").glob(f"*/{OUTCOME_FILE}"))


def test_forged_outcomes_are_redone_not_trusted(tmp_path, capsys):
    spec = spec_file(tmp_path / "s.toml", "[0.5, 1.0, 1.5]")
    out = tmp_path / "o"
    args = ["sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet"]
    assert cli(args, capsys)[0] == EXIT_OK
    true_summary = (out / "summary.csv").read_text()
    forged, deleted, failed = _outcomes(out)
    record = json.loads(forged.read_text())
    record["metrics"]["e1"] = {"settling_s": 0.001, "bound_s": 3.0, "pass": True, "band": 1e-3}
    forged.write_text(json.dumps(record))
    record = json.loads(deleted.read_text())
    record["has_result"] = False
    deleted.write_text(json.dumps(record))
    for name in ("result.npz", "metadata.json"):
        (deleted.parent / name).unlink()
    record = json.loads(failed.read_text())
    record.update(status="failed", has_result=False)  # metrics kept: not a failed run's
    failed.write_text(json.dumps(record))
    code, text, err = cli(args, capsys)
    assert code == EXIT_OK and "0 already done, 3 run now" in text, err + text

    def settling(csv_text: str) -> list[str]:
        return [line.split(",")[4] for line in csv_text.splitlines()[1:]]

    assert settling((out / "summary.csv").read_text()) == settling(true_summary)


# --- 5. sizes checked before anything is allocated ---------------------------------------------
@pytest.mark.parametrize("axis", [
    {"key": "initial_offset", "linspace": [0.0, 1.0, 10**9]},
    {"key": "initial_offset", "linspace": [0.0, 1.0, 2**62]},
    {"sample": "uniform", "samples": 10**9, "ranges": {"initial_offset": [0, 1]}},
    {"sample": "latin_hypercube", "samples": 10**12, "ranges": {"initial_offset": [0, 1]}},
])
def test_huge_counts_are_refused_before_allocation(axis):
    start = time.monotonic()
    with pytest.raises(ConfigError, match="at most 1000000"):
        parse_spec({"base": BASE, "axis": [axis]})
    assert time.monotonic() - start < 5


def test_an_axis_repeating_a_value_is_refused_before_validating_its_runs():
    start = time.monotonic()
    with pytest.raises(ConfigError, match="positions 0 and 1 .* same configuration"):
        parse_spec({"base": BASE, "axis": [{"key": "initial_offset",
                                            "linspace": [0.2, 0.2, 10**6]}]})
    assert time.monotonic() - start < 10


def test_large_sweeps_validate_each_section_once_with_progress(monkeypatch, capsys):
    calls = []
    original = spec_module._resolve_run

    def counting(base, values, index):
        calls.append(index)
        return original(base, values, index)

    monkeypatch.setattr(spec_module, "_resolve_run", counting)
    axes = [{"key": "controller_params.T_ec1", "linspace": [0.5, 2.0, 60]},
            {"key": "observer_params.T_o1", "linspace": [0.2, 0.8, 50]}]
    spec = parse_spec({"base": BASE, "axis": axes}, progress=True)
    assert len(spec.points) == 3000 and len(calls) == 110
    assert "validating the sweep" in capsys.readouterr().err
    for p in spec.points[::97]:  # the assembled configuration is the one resolved in full
        assert p.config == spec_module.resolve(spec.base, p.values)
    coupled = [{"key": "reference", "values": ["paper", "circle"]},
               {"key": "admittance_model", "values": ["joint", "task"]}]
    with pytest.raises(ConfigError, match="run 1 .*admittance_model"):
        parse_spec({"base": BASE, "axis": coupled})  # coupled fields still checked together


# --- 6. a broken Dask endpoint is "cannot reach" within a deadline ------------------------------
@contextlib.contextmanager
def local_server(reply: bytes | None):
    """A TCP server on 127.0.0.1 that sends ``reply`` (None: nothing) and then stays silent."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    held: list[socket.socket] = []
    stop = threading.Event()

    def serve() -> None:
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            held.append(conn)
            if reply is not None:
                with contextlib.suppress(OSError):
                    conn.sendall(reply)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    finally:
        stop.set()
        thread.join(5)
        for conn in held:
            conn.close()
        server.close()


@pytest.mark.parametrize("reply", [None, b"\xff" * 64, b"HTTP/1.1 200 OK\r\n\r\nhello", b""])
def test_broken_dask_endpoints_are_unreachable_within_a_deadline(reply):
    pytest.importorskip("distributed", reason="Dask distributed is not installed")
    from arbitrary_time.sweep.executors import DASK_GRACE, DaskExecutor

    with local_server(reply) as address:
        start = time.monotonic()
        with pytest.raises(ConfigError, match="cannot reach the Dask scheduler") as info:
            DaskExecutor(address, timeout=1.0)
        assert time.monotonic() - start < 1.0 + DASK_GRACE + 1
        assert str(info.value).count("cannot reach") == 1


def test_a_silent_tls_endpoint_and_other_schemes_are_refused():
    pytest.importorskip("distributed", reason="Dask distributed is not installed")
    from arbitrary_time.sweep.executors import DaskExecutor

    with local_server(None) as address:
        start = time.monotonic()
        with pytest.raises(ConfigError, match="no TLS handshake"):
            DaskExecutor(address.replace("tcp://", "tls://"), timeout=1.0)
        assert time.monotonic() - start < 3
    for address in ("ws://127.0.0.1:1", "inproc://x", "tcp://127.0.0.1:abc"):
        with pytest.raises(ConfigError, match="--dask"):
            DaskExecutor(address, timeout=1.0)


def test_dask_junk_through_the_command_line_is_exit_3(tmp_path, capsys):
    pytest.importorskip("distributed", reason="Dask distributed is not installed")
    with local_server(b"\xff" * 64) as address:
        code, _, err = cli(["sweep", str(spec_file(tmp_path / "s.toml")), "--out",
                            str(tmp_path / "o"), "--dask", address, "--quiet"], capsys)
    assert code == EXIT_BAD_INPUT and "cannot reach the Dask scheduler" in err
    assert one_error_line(err)


# --- 7. a user function failing on import or probe is a ConfigError naming it -------------------
FAILING = "import sys\nraise SystemExit(2)\n"


@pytest.mark.parametrize("path", ["os:system", "subprocess:Popen", "builtins:input",
                                  "builtins:exit", ".x:f", "atc_exits_on_import:f",
                                  "builtins:print", "json:loads"])
@pytest.mark.parametrize("kind", ["environment", "reference"])
def test_failing_functions_are_config_errors_naming_them(tmp_path, path, kind, capsys,
                                                         monkeypatch):
    (tmp_path / "atc_exits_on_import.py").write_text(FAILING)
    monkeypatch.syspath_prepend(str(tmp_path))
    flag = "--env-param" if kind == "environment" else "--reference-param"
    code, out, err = cli(["run", "--robot", "twolink", "--duration", "0.01", "--quiet",
                          f"--{kind}", "function", flag, f"function={path}",
                          "--allow-functions", "--out", str(tmp_path / "o")], capsys)
    assert code == EXIT_BAD_INPUT and path in err and one_error_line(err), err
    assert not (tmp_path / "o").exists()


def test_a_failing_function_is_refused_at_sweep_validation(tmp_path, capsys):
    spec = function_spec(tmp_path / "s.toml", "os:system")
    code, _, err = cli(["sweep", str(spec), "--out", str(tmp_path / "o"), "--quiet",
                        "--allow-functions"], capsys)
    assert code == EXIT_BAD_INPUT and "run 0" in err and "os:system" in err
    assert not (tmp_path / "o").exists()


# --- 8. zero-sample results wherever a result is read -------------------------------------------
@pytest.fixture
def empty_run(tmp_path) -> Path:
    with pytest.raises(SimulationDiverged) as info:
        simulate(SimulationConfig(duration=0.02, q0=(1e12, 0.0)))
    out = tmp_path / "run"
    info.value.result.save(out)
    assert SimulationResult.load(out).n_samples == 0
    return out


def test_zero_sample_results_are_handled_by_every_reader(empty_run, tmp_path, capsys):
    from arbitrary_time.metrics import summarize
    from arbitrary_time.study.measure import cell_metrics
    from arbitrary_time.sweep.runs import run_metrics

    code, out, err = cli(["export", str(empty_run), "--csv", "--out", str(tmp_path / "x")],
                         capsys)
    assert code == EXIT_OK and "0 rows" in out, err
    assert len((tmp_path / "x" / "result.csv").read_text().splitlines()) == 1  # the header
    for args in (["plot", str(empty_run), "--out", str(tmp_path / "p")],
                 ["replay", str(empty_run), "--html", str(tmp_path / "r.html")]):
        code, _, err = cli(args, capsys)
        assert code == EXIT_BAD_INPUT and one_error_line(err), err
    result = SimulationResult.load(empty_run)
    names, data = result.table()
    assert data.shape == (0, len(names))
    assert run_metrics(result) == {"samples": 0}
    assert summarize(result)["peak_torque"] is None
    assert cell_metrics(result)["alpha_max"] is None


# --- 9. the smaller ones -------------------------------------------------------------------------
def test_an_unknown_keep_name_is_refused_at_validation():
    with pytest.raises(ConfigError, match="no_such_array"):
        parse_spec({"sweep": {"keep": ["t", "no_such_array"]}, "base": BASE,
                    "axis": [{"key": "controller_params.T_ec1", "values": [1.0]}]})


def urdf_chain(path: Path, joints: int, mass: str = "1") -> Path:
    inertial = (f'<inertial><mass value="{mass}"/><inertia ixx="0.01" iyy="0.01" izz="0.01" '
                'ixy="0" ixz="0" iyz="0"/></inertial>')
    parts = ['<robot name="chain">', f'<link name="l0">{inertial}</link>']
    for i in range(1, joints + 1):
        parts += [f'<link name="l{i}">{inertial}</link>',
                  f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child '
                  f'link="l{i}"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/><limit lower="-1" '
                  'upper="1" effort="10" velocity="1"/></joint>']
    path.write_text("\n".join(parts + ["</robot>"]))
    return path


@pytest.mark.parametrize("case, needle", [
    ("duration_list", "not a list"),
    ("csv_tiny_step", "at least 1e-09 s apart"),
    ("csv_huge_value", "within ±1e+06"),
    ("urdf_2000_joints", "2000 moving joints"),
    ("urdf_denormal_mass", "mass >= 1e-09 kg"),
    ("mass_scale", "mass_scale"),
    ("payload_mass", "payload_mass"),
    ("payload_frame", "unknown payload frame"),
    ("payload_offset", "payload_offset"),
    ("inertia_scale", "inertia_scale"),
    ("plant_urdf_loop", "symlink loop"),
])
def test_smaller_bad_inputs_are_clear_errors(tmp_path, case, needle, capsys):
    args = ["run", "--duration", "0.02", "--quiet", "--out", str(tmp_path / "o")]
    if case == "duration_list":
        (tmp_path / "c.toml").write_text("duration = [1, 2]\n")
        args += ["--config", str(tmp_path / "c.toml")]
    elif case.startswith("csv"):
        rows = "0,1e-300,0\n1e-300,1e-300,0\n1,0,0\n" if case == "csv_tiny_step" else \
            "0,1e300,0\n1,-1e300,1e-300\n"
        (tmp_path / "r.csv").write_text("t,q1,q2\n" + rows)
        args += ["--robot", "twolink", "--reference-csv", str(tmp_path / "r.csv")]
    elif case.startswith("urdf"):
        joints, mass = (2000, "1") if case == "urdf_2000_joints" else (2, "1e-320")
        args += ["--urdf", str(urdf_chain(tmp_path / "arm.urdf", joints, mass))]
    elif case == "plant_urdf_loop":  # resolving the path must not raise RuntimeError
        (tmp_path / "loop.urdf").symlink_to("loop.urdf")
        (tmp_path / "c.toml").write_text('robot = "twolink"\n[plant]\nurdf = "loop.urdf"\n')
        args += ["--config", str(tmp_path / "c.toml")]
    else:
        value = {"mass_scale": "mass_scale=1e300", "payload_mass": "payload_mass=1e300",
                 "payload_frame": "payload_frame=no_such_frame",
                 "payload_offset": "payload_offset=1e9", "inertia_scale": "inertia_scale=1e-300"
                 }[case]
        args += ["--robot", "twolink", "--plant-param", value]
    start = time.monotonic()
    code, _, err = cli(args, capsys)
    assert code == EXIT_BAD_INPUT and needle in err and one_error_line(err), err
    assert time.monotonic() - start < 60 and not (tmp_path / "o").exists()


def _children(pid: int) -> list[int]:
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError, IndexError, ValueError):
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if int(fields[1]) == pid:
                kids.append(int(stat.parent.name))
    return kids


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_pool_workers_end_quietly_with_a_killed_parent(tmp_path):
    spec = spec_file(tmp_path / "s.toml", "[0.5, 0.7, 0.9, 1.1]", duration=30.0)
    log = tmp_path / "err.txt"
    with log.open("w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "arbitrary_time", "sweep", str(spec),
                                 "--out", str(tmp_path / "o"), "--workers", "2"],
                                stdout=subprocess.DEVNULL, stderr=err, env=ENV)
    try:
        deadline = time.monotonic() + 120
        while len(_children(proc.pid)) < 2 or "sweep" not in log.read_text():
            assert time.monotonic() < deadline and proc.poll() is None, log.read_text()
            time.sleep(0.2)
        workers = _children(proc.pid)
        time.sleep(1.0)  # the workers are inside their runs
        proc.kill()
        proc.wait(timeout=30)
        deadline = time.monotonic() + 20
        while any(Path(f"/proc/{w}").exists() and "Z" not in
                  Path(f"/proc/{w}/stat").read_text().rsplit(")", 1)[-1].split()[:1]
                  for w in workers):
            assert time.monotonic() < deadline, "a worker outlived its parent"
            time.sleep(0.2)
    finally:
        if proc.poll() is None:
            proc.kill()
    time.sleep(0.5)
    assert "Traceback" not in log.read_text()


# --- 10. certify and study: bad arguments, special files, signals, disks, workers --------------
@pytest.mark.parametrize("args", [
    ["certify", "--samples", "-3"], ["certify", "--samples", "99999999999"],
    ["certify", "--spec", "/nonexistent/spec.toml"], ["certify", "--robot", "twolink",
                                                       "--workers", "0"],
    ["certify", "--workers", "100000"], ["certify", "--dask", "nonsense"],
    ["sweep", "{spec}", "--workers", "100000"], ["sweep", "{spec}", "--workers", "-2"],
    ["study", "--workers", "100000", "--quick"], ["study", "--duration", "-1", "--quick"],
    ["study", "--axes", "no_such_axis"], ["study", "--urdf", "/dev/zero", "--quick"],
    ["paper", "--workers", "100000", "--quick"],
])
def test_bad_arguments_are_one_error_line(tmp_path, args, capsys):
    argv = [a.format(spec=spec_file(tmp_path / "s.toml")) for a in args]
    start = time.monotonic()
    code, _, err = cli([*argv, "--out", str(tmp_path / "o"), "--quiet"], capsys)
    assert code in (2, 3) and one_error_line(err), err
    assert time.monotonic() - start < 30
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


@pytest.mark.parametrize("kind", SPECIAL_FILE_KINDS)
def test_study_with_a_special_urdf_is_refused(tmp_path, kind, capsys):
    path = make_special_file(tmp_path / "arm.urdf", kind)
    code, _, err = cli(["study", "--urdf", str(path), "--quick", "--quiet", "--out",
                        str(tmp_path / "o")], capsys)
    assert code == EXIT_BAD_INPUT and one_error_line(err), err


def _start(args: list[str], log: Path) -> subprocess.Popen:
    with log.open("w") as err:
        return subprocess.Popen([sys.executable, "-m", "arbitrary_time", *args],
                                stdout=subprocess.DEVNULL, stderr=err, env=ENV)


def _stop(proc: subprocess.Popen, ready, log: Path) -> str:
    try:
        deadline = time.monotonic() + 180
        while not ready():
            assert time.monotonic() < deadline and proc.poll() is None, log.read_text()
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return log.read_text()


@pytest.mark.slow
def test_sigterm_during_certify_keeps_finished_runs_and_resumes(tmp_path, capsys):
    spec = tmp_path / "c.toml"
    spec.write_text(shipped_spec("twolink").read_text().replace("duration = 4.0",
                                                                "duration = 3.0"))
    out = tmp_path / "c"
    args = ["certify", "--spec", str(spec), "--samples", "6", "--out", str(out),
            "--workers", "1"]
    proc = _start(args, tmp_path / "err.txt")
    err = _stop(proc, lambda: len(_outcomes(out)) >= 1, tmp_path / "err.txt")
    assert proc.returncode == EXIT_TERMINATED, err
    assert "Traceback" not in err and "run the same command again to resume" in err
    stored = len(_outcomes(out))
    assert 1 <= stored < 6 and not (out / "certificate.json").exists()
    code, text, err = cli([*args, "--quiet"], capsys)
    assert code == EXIT_OK and f"{stored} stored earlier" in text, err


@pytest.mark.slow
def test_sigterm_during_study_leaves_nothing_and_a_rerun_works(tmp_path, capsys):
    out = tmp_path / "s"
    args = ["study", "--quick", "--axes", "delay", "--duration", "3", "--workers", "1",
            "--out", str(out)]
    log = tmp_path / "err.txt"
    proc = _start(args, log)
    started: list[float] = []

    def ready() -> bool:
        if not started and re.search(r"study: \S+", log.read_text()):
            started.append(time.monotonic())
        return bool(started) and time.monotonic() - started[0] > 2.0

    err = _stop(proc, ready, log)
    assert proc.returncode == EXIT_TERMINATED, err
    assert "Traceback" not in err and "terminated by SIGTERM" in err
    assert not out.exists() and not [p for p in tmp_path.iterdir()
                                     if p.name.startswith(".s.new")]
    code, _, err = cli([*args[:5], "1", *args[6:], "--quiet"], capsys)
    assert code == EXIT_OK and (out / "study.csv").exists(), err


@contextlib.contextmanager
def small_file_system(folder: Path, size: str, read_only: bool = False):
    """A tmpfs of ``size`` mounted at ``folder`` (read-only when asked); skips without root."""
    folder.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                      capture_output=True).returncode != 0:
        pytest.skip("mounting a tmpfs needs root (full and read-only disks are simulated "
                    "with one)")
    try:
        if read_only:
            subprocess.run(["mount", "-o", "remount,ro", str(folder)], check=True)
        else:  # fill it
            with contextlib.suppress(OSError), (folder / "filler").open("wb") as f:
                while True:
                    f.write(b"\0" * 65536)
                    f.flush()
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True)


@pytest.mark.parametrize("read_only", [False, True], ids=["full", "read-only"])
def test_full_and_read_only_disks_are_io_errors_for_every_command(tmp_path, read_only,
                                                                  capsys):
    run = tmp_path / "run"
    assert cli(["run", "--robot", "twolink", "--duration", "0.02", "--quiet", "--out",
                str(run)], capsys)[0] == EXIT_OK
    spec = spec_file(tmp_path / "s.toml", "[1.0]", duration=0.02)
    with small_file_system(tmp_path / "disk", "256k", read_only) as disk:
        before = sorted(p.name for p in disk.iterdir())
        commands = {
            "run": ["run", "--robot", "twolink", "--duration", "0.02", "--quiet", "--out",
                    str(disk / "r")],
            "export": ["export", str(run), "--csv", "--out", str(disk / "e")],
            "plot": ["plot", str(run), "--out", str(disk / "p")],
            "sweep": ["sweep", str(spec), "--out", str(disk / "s"), "--workers", "1",
                      "--quiet"],
        }
        for name, args in commands.items():
            code, _, err = cli(args, capsys)
            assert code == EXIT_IO and one_error_line(err), (name, err)
            left = sorted(p.name for p in disk.iterdir())
            assert set(left) - set(before) <= {".r.lock", ".s.lock", "e", "p", "s", "r"}, left
            for folder in ("e", "p"):  # nothing half-written inside what was created
                assert not [p for p in (disk / folder).glob("*")
                            if p.is_file() and p.stat().st_size] \
                    if (disk / folder).exists() else True
    assert SimulationResult.load(run).n_samples > 0


def test_two_runs_into_one_folder_leave_the_second(tmp_path, capsys):
    out = tmp_path / "o"
    for offset in ("0.1", "0.3"):
        assert cli(["run", "--robot", "twolink", "--duration", "0.02", "--quiet",
                    "--initial-offset", offset, "--out", str(out)], capsys)[0] == EXIT_OK
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["config"]["initial_offset"] == 0.3
    assert np.isfinite(SimulationResult.load(out)["q"]).all()
