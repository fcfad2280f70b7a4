"""Hostile inputs to the CLI and loaders: robot names that aim output elsewhere, special files,
concurrent runs, signals, step-0 divergence, oversized or meaningless runs, tampered results.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from arbitrary_time import SimulationResult, load_robot
from arbitrary_time.cli import main
from arbitrary_time.exceptions import (
    EXIT_BAD_INPUT,
    EXIT_DIVERGED,
    EXIT_HANGUP,
    EXIT_IO,
    EXIT_OK,
    EXIT_TERMINATED,
)
from arbitrary_time.naming import default_output_dir, file_name_part, printable
from arbitrary_time.testing import SPECIAL_FILE_KINDS, make_special_file

ROOT = Path(__file__).resolve().parent.parent
SHORT = ["--duration", "0.02", "--quiet"]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def twolink_text() -> str:
    return load_robot("twolink").urdf_path.read_text()


def renamed_urdf(directory: Path, file: str, name: str) -> Path:
    """The twolink URDF with ``<robot name=...>`` replaced by ``name`` (raw XML attribute)."""
    text = re.sub(r'<robot name="[^"]*"', f'<robot name="{name}"', twolink_text(), count=1)
    path = directory / file
    path.write_text(text)
    return path


@pytest.fixture
def in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.chdir(tmp_path)
    return tmp_path


# --- 1. output names from untrusted robot names -------------------------------------------------
@pytest.mark.parametrize("name", ["/tmp/any/absolute/dir", "../../x", "x&#10;error: forged",
                                  "..", ".hidden", "a&#x9b;31m&#x202e;",
                                  "n" * 5000])
def test_hostile_robot_name_stays_inside_the_output_root(in_tmp: Path, name: str,
                                                         capsys) -> None:
    urdf = renamed_urdf(in_tmp, "arm.urdf", name)
    code, out, err = run_cli(["run", "--urdf", str(urdf), "--duration", "0.02"], capsys)
    assert code == EXIT_OK, err
    runs = [p for p in (in_tmp / "atc-out").iterdir() if not p.name.endswith(".lock")]
    assert len(runs) == 1 and runs[0].is_dir() and not runs[0].name.startswith(".")
    assert runs[0].resolve().parent == (in_tmp / "atc-out").resolve()
    assert SimulationResult.load(runs[0]).n_samples > 0
    assert not Path("/tmp/any/absolute/dir/config.toml").exists()
    assert sorted(p.name for p in in_tmp.iterdir()) == ["arm.urdf", "atc-out"]
    for line in (out + err).splitlines():  # no forged line, no raw escape sequence
        assert not line.startswith("error:") and not {"\x9b", "\u202e"} & set(line)


def test_two_urdfs_with_one_robot_name_get_two_folders(in_tmp: Path, capsys) -> None:
    (in_tmp / "a").mkdir()
    (in_tmp / "b").mkdir()
    first = renamed_urdf(in_tmp / "a", "arm.urdf", "same")
    second = renamed_urdf(in_tmp / "b", "arm.urdf", "same")
    for urdf in (first, second):
        assert run_cli(["run", "--urdf", str(urdf), *SHORT], capsys)[0] == EXIT_OK
    folders = sorted(p for p in (in_tmp / "atc-out").iterdir() if p.is_dir())
    assert len(folders) == 2 and all(f.name.startswith("same-") for f in folders)
    sources = {SimulationResult.load(f).metadata["robot"]["urdf"] for f in folders}
    assert sources == {str(first.resolve()), str(second.resolve())}


def test_name_helpers() -> None:
    assert file_name_part("../../etc") == "etc"
    assert file_name_part("/") == "robot"
    assert len(file_name_part("x" * 10**5)) <= 64
    assert default_output_dir("panda") == Path("atc-out/panda")
    assert default_output_dir("a/../b", Path("/x/y.urdf")).parent == Path("atc-out")
    assert printable("a\nerror: b\x1b[2J\r") == "a\\nerror: b\\x1b[2J\\r"
    assert printable("Gelenk ä 関節") == "Gelenk ä 関節"


def test_error_messages_escape_untrusted_text(tmp_path: Path, capsys) -> None:
    urdf = renamed_urdf(tmp_path, "arm.urdf", "fine")
    code, _, err = run_cli(["run", "--urdf", str(urdf), "--lock", "j\nerror: forged", *SHORT,
                            "--out", str(tmp_path / "o")], capsys)
    assert code == EXIT_BAD_INPUT
    assert err.count("\n") == 1 and err.startswith("error:"), err


# --- 2. special files for every file the toolkit reads ------------------------------------------
def special_file(directory: Path, kind: str, name: str) -> Path:
    return make_special_file(directory / name, kind)


KINDS = list(SPECIAL_FILE_KINDS)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("flag, name", [("--config", "run.toml"), ("--config", "meta.json"),
                                        ("--reference-csv", "ref.csv"), ("--urdf", "arm.urdf")])
def test_special_input_files_are_refused_at_once(tmp_path: Path, kind: str, flag: str,
                                                 name: str, capsys) -> None:
    path = special_file(tmp_path, kind, name)
    start = time.monotonic()
    code, _, err = run_cli(["run", flag, str(path), *SHORT, "--out", str(tmp_path / "o")],
                           capsys)
    assert code == EXIT_BAD_INPUT, err
    assert time.monotonic() - start < 30, "a FIFO must never block"
    assert (path.name in err or "/dev/zero" in err) and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("kind", KINDS)
def test_special_urdf_is_refused_by_check(tmp_path: Path, kind: str, capsys) -> None:
    path = special_file(tmp_path, kind, "arm.urdf")
    code, _, err = run_cli(["check", "--urdf", str(path)], capsys)
    assert code == EXIT_BAD_INPUT, err


@pytest.mark.parametrize("kind", KINDS + ["file", "missing"])
def test_special_replay_folder_is_bad_input(tmp_path: Path, kind: str, capsys) -> None:
    path = tmp_path / "run"
    if kind == "file":
        path.write_text("x")
    elif kind != "missing":
        special_file(tmp_path, kind, "run")
    code, _, err = run_cli(["replay", str(path), "--html", str(tmp_path / "r.html")], capsys)
    assert code == EXIT_BAD_INPUT, err


def test_oversized_config_is_refused(tmp_path: Path, capsys) -> None:
    path = tmp_path / "big.toml"
    path.write_bytes(b"")
    os.truncate(path, 2**34)  # sparse
    code, _, err = run_cli(["run", "--config", str(path), *SHORT], capsys)
    assert code == EXIT_BAD_INPUT and "larger than" in err


# --- 3/4. concurrent runs and signals with real processes ---------------------------------------
class Run:
    """A long ``atc-sim run`` in a real process, its stderr in a file."""

    def __init__(self, out: Path, log: Path) -> None:
        self.log = log
        with log.open("w") as err:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "arbitrary_time", "run", "--robot", "twolink",
                 "--duration", "1000", "--record-every", "100", "--out", str(out)],
                stdout=subprocess.DEVNULL, stderr=err, env=ENV)

    def wait_until_stepping(self) -> None:
        """Block until the progress bar counts steps (the loop runs)."""
        deadline = time.monotonic() + 120
        stepping = re.compile(r"simulating twolink:.*\| *[1-9]")
        while not stepping.search(self.log.read_text()):
            assert time.monotonic() < deadline and self.proc.poll() is None, self.log.read_text()
            time.sleep(0.2)

    def stop(self, signum: int) -> str:
        self.proc.send_signal(signum)
        self.proc.wait(timeout=120)
        return self.log.read_text()

    def __enter__(self) -> Run:
        return self

    def __exit__(self, *exc) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


@pytest.mark.parametrize("signum, code", [(signal.SIGTERM, EXIT_TERMINATED),
                                          (signal.SIGHUP, EXIT_HANGUP)])
def test_signal_saves_a_partial_result(tmp_path: Path, signum: int, code: int) -> None:
    out = tmp_path / "run"
    with Run(out, tmp_path / "err.txt") as run:
        run.wait_until_stepping()
        err = run.stop(signum)
    assert run.proc.returncode == code, err
    assert "partial result (terminated) saved" in err
    assert f"error: terminated by {signal.Signals(signum).name}" in err
    assert "Traceback" not in err
    result = SimulationResult.load(out)
    assert result.status == "terminated" and result.n_samples >= 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "terminated"


def test_second_concurrent_run_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "run"
    with Run(out, tmp_path / "err.txt") as first:
        first.wait_until_stepping()
        second = subprocess.run([sys.executable, "-m", "arbitrary_time", "run", "--robot",
                                 "twolink", *SHORT, "--out", str(out)], capture_output=True,
                                text=True, env=ENV, timeout=300)
        assert second.returncode == EXIT_IO, second.stderr
        assert "another run is writing this output folder" in second.stderr
        assert not out.exists(), "the refused run wrote nothing"
        first.stop(signal.SIGTERM)
    assert first.proc.returncode == EXIT_TERMINATED
    assert SimulationResult.load(out).status == "terminated"


# --- 5. divergence at step 0 --------------------------------------------------------------------
@pytest.mark.parametrize("args", [["--q0", "1e12 0"], ["--controller-param", "T_ec1=1e-300"],
                                  ["--noise-dq", "1e300"], ["--env-param", "ke=1e300"],
                                  ["--reference-param", "amplitude=1e300"],
                                  ["--reference-param", "frequency=1e6"]])
def test_step_zero_divergence_exits_4_and_saves_a_valid_empty_result(tmp_path: Path, args,
                                                                     capsys) -> None:
    out = tmp_path / "o"
    assert run_cli(["--robot", "twolink", *SHORT, "--out", str(out)], capsys)[0] == EXIT_OK
    code, _, err = run_cli(["--robot", "twolink", *SHORT, "--out", str(out), *args], capsys)
    assert code == EXIT_DIVERGED, err
    assert "step 0" in err and "internal error" not in err
    result = SimulationResult.load(out)
    assert (result.status, result.n_samples) == ("diverged", 0)
    assert result["q"].shape == (0, 2)
    assert json.loads((out / "summary.json").read_text())["status"] == "diverged"


def test_extreme_csv_reference_diverges_cleanly(tmp_path: Path, capsys) -> None:
    csv = tmp_path / "ref.csv"
    csv.write_text("t,q1,q2\n0,1e300,0\n1,-1e300,0\n")
    code, _, err = run_cli(["--robot", "twolink", *SHORT, "--reference-csv", str(csv),
                            "--out", str(tmp_path / "o")], capsys)
    assert code in (EXIT_DIVERGED, EXIT_BAD_INPUT), err
    assert "internal error" not in err


# --- 6/9. sizes bounded up front, meaningless runs refused --------------------------------------
@pytest.mark.parametrize("args, flag", [
    (["--duration", "1e9"], "--duration"),
    (["--duration", "1e6"], "--duration"),
    (["--control-period", "1e-12"], "--control-period"),
    (["--duration", "2e4"], "--record-every"),
    (["--plant-step", "1e-300"], "--plant-step"),
    (["--duration", "1.5e-4"], "--duration"),
    (["--lock", "joint1", "joint2"], "nv = 0"),
])
def test_oversized_and_meaningless_runs_are_refused_before_running(tmp_path: Path, args, flag,
                                                                   capsys) -> None:
    start = time.monotonic()
    code, _, err = run_cli(["--robot", "twolink", "--quiet", "--out", str(tmp_path / "o"),
                            *args], capsys)
    assert code == EXIT_BAD_INPUT, err
    assert flag in err
    assert time.monotonic() - start < 60
    assert not (tmp_path / "o").exists()


# --- 8. replay trusts nothing on disk -----------------------------------------------------------
@pytest.fixture
def saved_run(tmp_path: Path, capsys) -> Path:
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(twolink_text())
    out = tmp_path / "run"
    assert run_cli(["--urdf", str(urdf), *SHORT, "--out", str(out)], capsys)[0] == EXIT_OK
    return out


def rewrite_metadata(run: Path, change) -> None:
    """Edit metadata.json in place (the checksum covers result.npz only)."""
    path = run / "metadata.json"
    document = json.loads(path.read_text())
    change(document)
    path.write_text(json.dumps(document))


@pytest.mark.parametrize("change, needle", [
    (lambda d: d.update(robot=["twolink"]), "robot"),
    (lambda d: d.update(config="fast"), "config"),
    (lambda d: d["config"].update(lock=5), "lock"),
    (lambda d: d["config"].update(gravity="down"), "gravity"),
    (lambda d: d["robot"].update(source="panda"), "not the one this run recorded"),
    (lambda d: d["robot"].update(urdf_sha256=7), "urdf_sha256"),
])
def test_replay_refuses_type_confused_or_redirected_metadata(saved_run: Path, change, needle,
                                                             capsys) -> None:
    rewrite_metadata(saved_run, change)
    code, _, err = run_cli(["replay", str(saved_run), "--html", str(saved_run.parent / "r.html")],
                           capsys)
    assert code == EXIT_BAD_INPUT, err
    assert needle in err and "internal error" not in err


def test_replay_refuses_an_edited_urdf(saved_run: Path, capsys) -> None:
    urdf = saved_run.parent / "arm.urdf"
    urdf.write_text(urdf.read_text().replace('xyz="1.0 0 0"', 'xyz="1.5 0 0"', 1))
    code, _, err = run_cli(["replay", str(saved_run), "--html", str(saved_run.parent / "r.html")],
                           capsys)
    assert code == EXIT_BAD_INPUT and "SHA-256" in err, err


@pytest.mark.parametrize("arrays", [{"t": np.arange(3.0)},
                                    {"t": np.zeros(0), "q": np.zeros((0, 2))}])
def test_replay_refuses_results_without_q_or_samples(saved_run: Path, arrays, capsys) -> None:
    meta = SimulationResult.load(saved_run).metadata
    SimulationResult(arrays, meta).save(saved_run, {"config.toml": b"", "summary.json": b"{}"})
    code, _, err = run_cli(["replay", str(saved_run), "--html", str(saved_run.parent / "r.html")],
                           capsys)
    assert code == EXIT_BAD_INPUT and "nothing to replay" in err, err


def test_replay_html_never_overwrites_the_run(saved_run: Path, capsys) -> None:
    before = (saved_run / "result.npz").read_bytes()
    code, _, err = run_cli(["replay", str(saved_run), "--html", str(saved_run / "result.npz")],
                           capsys)
    assert code == EXIT_BAD_INPUT, err
    assert (saved_run / "result.npz").read_bytes() == before


# --- 10. former exit-1 cases --------------------------------------------------------------------
def test_run_html_over_its_own_result_is_refused(tmp_path: Path, capsys) -> None:
    out = tmp_path / "o"
    code, _, err = run_cli(["--robot", "twolink", *SHORT, "--out", str(out), "--html",
                            str(out / "result.npz")], capsys)
    assert code == EXIT_BAD_INPUT and "result.npz" in err, err


def test_run_html_inside_the_output_is_part_of_the_unit(tmp_path: Path, capsys) -> None:
    out = tmp_path / "o"
    args = ["--robot", "twolink", *SHORT, "--out", str(out), "--html", str(out / "replay.html")]
    assert run_cli(args, capsys)[0] == EXIT_OK
    assert run_cli(args[:-2], capsys)[0] == EXIT_OK  # a later run without --html replaces it
    assert not (out / "replay.html").exists()


def test_html_on_a_read_only_file_system_is_an_io_error(tmp_path: Path, capsys,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    import errno

    from arbitrary_time import files

    original = files._write_synced

    def refuse(path, data):
        if str(path).endswith(".tmp"):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS))
        original(path, data)

    monkeypatch.setattr(files, "_write_synced", refuse)
    code, _, err = run_cli(["--robot", "twolink", *SHORT, "--out", str(tmp_path / "o"),
                            "--html", str(tmp_path / "replay.html")], capsys)
    assert code == EXIT_IO, err
    assert "Read-only file system" in err and "internal error" not in err
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".")) == ["o"]


def test_huge_robot_name_in_toml_is_bad_input(tmp_path: Path, capsys) -> None:
    config = tmp_path / "run.toml"
    config.write_text(f'robot = "{"a" * 100_000}.urdf"\n')
    code, _, err = run_cli(["run", "--config", str(config), *SHORT], capsys)
    assert code == EXIT_BAD_INPUT, err


def test_deeply_nested_json_config_is_bad_input(tmp_path: Path, capsys) -> None:
    config = tmp_path / "run.json"
    config.write_text("[" * 100_000 + "]" * 100_000)
    code, _, err = run_cli(["run", "--config", str(config), *SHORT], capsys)
    assert code == EXIT_BAD_INPUT and "nested" in err, err


def test_urdfdom_messages_go_into_the_error_not_the_terminal(capfd) -> None:
    """urdfdom prints to fd 2 before Pinocchio raises; the lines end up in ModelLoadError.

    The validator refuses this mimic before Pinocchio sees it when loading normally, so the
    Pinocchio step is called directly here.
    """
    from arbitrary_time.exceptions import ModelLoadError
    from arbitrary_time.model import _build

    text = twolink_text().replace('<joint name="joint2" type="revolute">',
                                  '<joint name="joint2" type="revolute">'
                                  '<mimic joint="joint1" multiplier="abc"/>', 1)
    with pytest.raises(ModelLoadError, match=r"urdfdom: .*multiplier value \(abc\)"):
        _build(text, True, "arm.urdf")
    out, err = capfd.readouterr()
    assert (out, err) == ("", "")


@pytest.mark.parametrize("kind", ["fifo", "dev_zero"])
def test_special_mesh_file_falls_back_without_hanging(tmp_path: Path, kind: str) -> None:
    """A mesh that is a FIFO or /dev/zero is drawn as a fallback box; nothing blocks."""
    from arbitrary_time.exceptions import MeshFallbackWarning
    from arbitrary_time.visualization import replay_html

    special_file(tmp_path, kind, "link.stl")
    text = twolink_text().replace(
        "<visual>", '<visual><geometry><mesh filename="link.stl"/></geometry></visual><visual>', 1)
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text)
    model = load_robot(str(urdf))
    with pytest.warns(MeshFallbackWarning, match="link.stl"):
        page = replay_html(model, np.arange(3) * 0.1, np.zeros((3, 2)))
    assert "<html" in page.lower()
