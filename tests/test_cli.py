"""The atc-sim command line, in-process and as a subprocess: exit codes and one-line errors."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from arbitrary_time import SimulationResult
from arbitrary_time.cli import main
from arbitrary_time.cli_options import flag_of
from arbitrary_time.config import SimulationConfig
from arbitrary_time.exceptions import (
    EXIT_BAD_INPUT,
    EXIT_CHECK_FAILED,
    EXIT_CLAIMS_FAILED,
    EXIT_DIVERGED,
    EXIT_INTERRUPTED,
    EXIT_IO,
    EXIT_OK,
    EXIT_USAGE,
)
from arbitrary_time.robots import project_robots_dir

SHORT = ["--duration", "0.05", "--quiet"]


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    """Call main() in-process; return (exit code, stdout, stderr)."""
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(err: str) -> None:
    """A failure prints exactly one 'error: ...' line and no traceback."""
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("error:")]
    assert len(lines) == 1, err
    assert "Traceback" not in err


# --------------------------------------------------------------------------------------------
def test_list_names_every_registry(capsys):
    code, out, _ = run_cli(["list"], capsys)
    assert code == EXIT_OK
    for word in ("twolink", "panda", "arbitrary_time", "momentum", "predefined_time",
                 "joint_spring", "contact", "oracle", "sinusoid"):
        assert word in out


def test_list_params_shows_defaults_and_units(capsys):
    code, out, _ = run_cli(["list", "--params"], capsys)
    assert code == EXIT_OK
    assert "T_o1 = 1.0 [s]" in out and "gamma_o = 470.0 [1/s]" in out
    assert "ke = [10.0] [N m/rad]" in out


@pytest.mark.parametrize("command", ["run", "check", "paper", "replay", "list"])
def test_help_of_every_subcommand(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "usage: atc-sim" in out


def test_run_help_shows_defaults_with_units(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "control period" in out or "period h" in out
    assert "[s] (default 0.0001)" in out
    assert "[s] (default 10.0)" in out


def test_run_help_has_one_flag_per_config_field_and_no_duplicate_defaults(capsys):
    """The flags are generated from SimulationConfig: each field has a documented flag whose
    help shows its default once (argparse's own "(default: None)" never appears).
    """
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "(default: " not in out
    for field in dataclasses.fields(SimulationConfig):
        if field.metadata.get("cli") is False:
            continue
        assert flag_of(field) in out, field.name
        assert field.metadata.get("doc"), f"config field {field.name} has no doc"


def test_generated_flags_set_the_config(tmp_path, capsys):
    from arbitrary_time.cli import _config_from_args, get_argument_parser

    args = get_argument_parser().parse_args([
        "run", "--robot", "twolink", "--duration", "0.5", "--no-admittance", "--q0", "0.1 0.2",
        "--torque-limit", "50 60", "--lock", "--observer-param", "T_o1=0.5",
        "--rate-source", "sliding_mode", "--env-param", "ke=[3.0]", "--seed", "4"])
    config = _config_from_args(args)
    assert config.duration == 0.5 and config.admittance is False and config.seed == 4
    assert config.q0 == (0.1, 0.2) and config.torque_limit == (50.0, 60.0)
    assert config.lock == ()
    assert config.observer_params == {"T_o1": 0.5, "rate_source": "sliding_mode"}
    assert config.environment_params == {"ke": (3.0,)}
    untouched = _config_from_args(get_argument_parser().parse_args(["run"]))
    assert untouched == SimulationConfig()


def test_run_writes_results_and_summary(tmp_path, capsys):
    out_dir = tmp_path / "run"
    code, out, err = run_cli(["--robot", "twolink", "--duration", "0.05", "--out",
                              str(out_dir)], capsys)
    assert code == EXIT_OK, err
    for name in ("result.npz", "metadata.json", "config.toml", "summary.json"):
        assert (out_dir / name).is_file()
    assert "peak |tau|" in out and str(out_dir) in out
    assert "simulating twolink" in err and "100%" in err  # the progress bar, with ETA
    assert "from not settled" not in out
    result = SimulationResult.load(out_dir)
    assert result.status == "completed"
    assert np.all(np.isfinite(result["q"]))


def test_summary_says_plainly_what_did_not_settle(tmp_path, capsys):
    code, out, _ = run_cli(["--robot", "twolink", "--duration", "0.05", "--out",
                            str(tmp_path)], capsys)
    assert code == EXIT_OK
    # 0.05 s is far shorter than every bound: s_ec cannot have settled yet
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("s_ec"))
    assert "has not settled below 0.001 rad/s by the end" in line
    assert "the run ends before it" in line


@pytest.mark.parametrize("cached", [True, False])
def test_compile_notice_only_with_an_empty_kernel_cache(cached, tmp_path, capsys,
                                                        monkeypatch):
    import arbitrary_time.progress as progress

    monkeypatch.setattr(progress, "kernels_cached", lambda: cached)
    code, _, err = run_cli(["--robot", "twolink", "--duration", "0.01", "--out",
                            str(tmp_path)], capsys)
    assert code == EXIT_OK
    assert (progress.COMPILE_NOTICE in err) is (not cached)
    code, _, err = run_cli(["--robot", "twolink", *SHORT, "--out", str(tmp_path)], capsys)
    assert err == ""  # --quiet: no notice either


def test_kernels_are_cached_after_a_run():
    from arbitrary_time.progress import kernels_cached
    from arbitrary_time.simulation import simulate

    simulate(duration=0.001)  # compiles (or loads) and writes numba's cache
    assert kernels_cached()


def test_warnings_print_as_one_line(tmp_path, capsys):
    urdf = Path(__file__).parent / "urdf_corpus" / "triangle_inequality.urdf"
    code, _, err = run_cli(["--urdf", str(urdf), *SHORT, "--out", str(tmp_path)], capsys)
    warning_lines = [ln for ln in err.splitlines() if "triangle inequality" in ln]
    assert code == EXIT_OK
    assert len(warning_lines) == 1 and warning_lines[0].startswith("warning: URDF defect: ")
    assert "warnings.warn" not in err and "Warning" not in err
    code, out, err = run_cli(["check", "--urdf", str(urdf)], capsys)
    assert code in (EXIT_OK, EXIT_CHECK_FAILED)
    assert len([ln for ln in out.splitlines() if "triangle inequality" in ln]) == 1
    assert "triangle inequality" not in err
    code, _, err = run_cli(["check", "--urdf", str(urdf), "--allow-bad-inertia"], capsys)
    assert code in (EXIT_OK, EXIT_CHECK_FAILED) and "--allow-bad-inertia is retired" in err
    code, _, err = run_cli(["check", "--urdf", str(urdf), "--strict"], capsys)
    assert code == EXIT_BAD_INPUT and "strict mode refuses defects" in err


def test_quiet_prints_nothing(tmp_path, capsys):
    code, out, err = run_cli(["--robot", "twolink", *SHORT, "--out", str(tmp_path)], capsys)
    assert code == EXIT_OK and out == "" and err == ""


def test_config_file_and_flags_override(tmp_path, capsys):
    cfg = tmp_path / "run.toml"
    cfg.write_text('robot = "twolink"\nduration = 0.03\nobserver = "momentum"\n'
                   '[observer_params]\ngain = 20.0\n')
    out_dir = tmp_path / "out"
    code, _, err = run_cli(["run", "--config", str(cfg), "--duration", "0.02", "--quiet",
                            "--out", str(out_dir)], capsys)
    assert code == EXIT_OK, err
    meta = json.loads((out_dir / "metadata.json").read_text())
    assert meta["config"]["duration"] == 0.02
    assert meta["config"]["observer"] == "momentum"
    assert meta["config"]["observer_params"] == {"gain": 20.0}


def test_saved_config_reproduces_the_run(tmp_path, capsys):
    first, second = tmp_path / "a", tmp_path / "b"
    code, _, err = run_cli(["--robot", "twolink", "--duration", "0.03", "--quiet",
                            "--controller-param", "T_ec1=0.8", "--env-param", "ke=5",
                            "--out", str(first)], capsys)
    assert code == EXIT_OK, err
    for config in (first / "config.toml", first / "metadata.json"):
        code, _, err = run_cli(["run", "--config", str(config), "--quiet", "--out",
                                str(second)], capsys)
        assert code == EXIT_OK, err
        assert (first / "result.npz").read_bytes() == (second / "result.npz").read_bytes()


@pytest.mark.parametrize("args, code, needle", [
    (["--robot", "nope"], EXIT_BAD_INPUT, "unknown robot"),
    (["--urdf", "/no/such/arm.urdf"], EXIT_BAD_INPUT, "not found"),
    (["run", "--bogus-flag"], EXIT_USAGE, "unrecognized arguments"),
    (["run", "--duration"], EXIT_USAGE, "expected one argument"),
    (["run", "--duration", "abc"], EXIT_USAGE, "invalid float value"),
    (["--robot", "twolink", "--duration", "-1"], EXIT_BAD_INPUT, "duration"),
    (["--robot", "twolink", "--controller-param", "rho_ec1=1.5"], EXIT_BAD_INPUT, "rho_ec1"),
    (["--robot", "twolink", "--observer-param", "T_o1=0"], EXIT_BAD_INPUT, "T_o1"),
    (["--robot", "twolink", "--controller-param", "band=-1"], EXIT_BAD_INPUT, "band"),
    (["--robot", "twolink", "--controller-param", "nope=1"], EXIT_BAD_INPUT, "valid:"),
    (["--robot", "twolink", "--control-period", "1e-4", "--plant-step", "3e-5"],
     EXIT_BAD_INPUT, "whole multiple"),
    (["--robot", "twolink", "--reference", "paper", "--lock", "joint9"], EXIT_BAD_INPUT,
     "unknown joint"),
    (["--robot", "panda", "--reference", "paper"], EXIT_BAD_INPUT, "2-joint"),
    (["--robot", "twolink", "--ee-frame", "tool"], EXIT_USAGE, "--env-param frame="),
    (["--robot", "twolink", "--contact-stiffness", "10"], EXIT_USAGE, "--env-param stiffness="),
    (["--robot", "twolink", "--environment", "contact", "--env-param", "frame='nowhere'"],
     EXIT_BAD_INPUT, "frame"),
    (["check"], EXIT_USAGE, "required"),
    (["replay", "/no/such/dir"], EXIT_BAD_INPUT, "/no/such/dir"),
])
def test_bad_input_gives_one_line_and_its_code(args, code, needle, tmp_path, capsys):
    got, _, err = run_cli([*args, *(["--out", str(tmp_path / "o")] if args[0] != "replay"
                                    and args[0] != "check" else [])], capsys)
    assert got == code, err
    assert_one_line_error(err)
    assert needle in err


@pytest.mark.parametrize("text, needle", [
    ("duration = ", "invalid configuration file"),
    ("durration = 1.0", "unknown configuration key"),
    ('integrator = "leapfrog"', "integrator"),
    ("[observer_params]\nrho_o1 = 3.0", "rho_o1"),
    ('observer = "kalman"', "unknown observer"),
    ("duration = true", "duration"),
])
def test_bad_toml(text, needle, tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(f'robot = "twolink"\n{text}\n')
    code, _, err = run_cli(["run", "--config", str(cfg), *SHORT, "--out",
                            str(tmp_path / "o")], capsys)
    assert code == EXIT_BAD_INPUT, err
    assert_one_line_error(err)
    assert needle in err and "bad.toml" in err


def test_unknown_key_lists_valid_keys(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("speed = 2\n")
    code, _, err = run_cli(["run", "--config", str(cfg)], capsys)
    assert code == EXIT_BAD_INPUT and "control_period" in err


def test_diverged_run_saves_partial_result(tmp_path, capsys):
    out_dir = tmp_path / "div"
    code, _, err = run_cli(["--robot", "twolink", "--quiet", "--duration", "0.2",
                            "--record-every", "1", "--observer", "none",
                            "--controller", "computed_torque", "--controller-param",
                            "kp=1e9", "--controller-param", "kv=0", "--out",
                            str(out_dir)], capsys)
    assert code == EXIT_DIVERGED, err
    assert_one_line_error(err)
    assert "diverged" in err
    result = SimulationResult.load(out_dir)
    assert result.status == "diverged"
    assert len(result["t"]) > 1
    assert np.all(np.isfinite(result["tau"]))


def test_unwritable_output_is_an_io_error(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code, _, err = run_cli(["--robot", "twolink", *SHORT, "--out", str(blocker)], capsys)
    assert code == EXIT_IO, err
    assert_one_line_error(err)
    assert blocker.read_text() == "not a folder"


def test_check_passes_and_fails(capsys, monkeypatch):
    code, out, _ = run_cli(["check", "--robot", "twolink"], capsys)
    assert code == EXIT_OK and "check: PASS" in out
    import dataclasses

    import arbitrary_time.check as check

    real = check.check_robot

    def broken(model, **kwargs):  # a model whose M is far from symmetric
        report = real(model, **kwargs)
        ids = tuple(dataclasses.replace(c, value=1.0) if c.key == "symmetry" else c
                    for c in report.identities)
        return dataclasses.replace(report, identities=ids)

    monkeypatch.setattr(check, "check_robot", broken)
    code, out, err = run_cli(["check", "--robot", "twolink"], capsys)
    assert code == EXIT_CHECK_FAILED
    assert "check: FAIL" in out
    assert_one_line_error(err)


def test_check_bad_urdf_is_bad_input(tmp_path, capsys):
    urdf = tmp_path / "bad.urdf"
    urdf.write_text("<robot name='x'><link name='a'>")
    code, _, err = run_cli(["check", "--urdf", str(urdf)], capsys)
    assert code == EXIT_BAD_INPUT
    assert_one_line_error(err)
    assert "bad.urdf" in err


def test_replay_html_of_a_run(tmp_path, capsys):
    out_dir = tmp_path / "run"
    assert run_cli(["--robot", "twolink", *SHORT, "--out", str(out_dir)], capsys)[0] == 0
    html = tmp_path / "replay.html"
    code, out, err = run_cli(["replay", str(out_dir), "--html", str(html)], capsys)
    assert code == EXIT_OK, err
    assert html.stat().st_size > 100_000 and "<html" in html.read_text()[:2000].lower()


def test_replay_of_a_corrupt_recording(tmp_path, capsys):
    out_dir = tmp_path / "run"
    assert run_cli(["--robot", "twolink", *SHORT, "--out", str(out_dir)], capsys)[0] == 0
    blob = bytearray((out_dir / "result.npz").read_bytes())
    blob[len(blob) // 2] ^= 0x01
    (out_dir / "result.npz").write_bytes(bytes(blob))
    code, _, err = run_cli(["replay", str(out_dir), "--html", str(tmp_path / "r.html")],
                           capsys)
    assert code == EXIT_BAD_INPUT
    assert_one_line_error(err)
    assert not (tmp_path / "r.html").exists()


def test_paper_quick_check_exit_code_follows_the_verdict(tmp_path, capsys):
    code, out, err = run_cli(["paper", "--quick", "--quiet", "--check", "--out", str(tmp_path)],
                             capsys)
    passed = json.loads((tmp_path / "metrics.json").read_text())["passed"]
    assert code == (EXIT_OK if passed else EXIT_CLAIMS_FAILED), err
    verdict = "all claims PASS" if passed else "some claims FAIL"
    assert out.strip().splitlines() == [verdict + ("" if passed else
                                                   f" (see {tmp_path / 'report.md'})")]


@pytest.mark.parametrize("passed", [True, False])
@pytest.mark.parametrize("check", [True, False])
def test_paper_exit_code_and_quiet_verdict(passed, check, tmp_path, capsys, monkeypatch):
    import arbitrary_time.paper as paper

    def fake_run_paper(out_dir, **_):
        return paper.PaperOutputs(out_dir / "report.md", out_dir / "metrics.json", {}, passed)

    monkeypatch.setattr(paper, "run_paper", fake_run_paper)
    code, out, err = run_cli(["paper", "--quiet", *(["--check"] * check), "--out",
                              str(tmp_path)], capsys)
    assert code == (EXIT_CLAIMS_FAILED if check and not passed else EXIT_OK)
    assert ("all claims PASS" if passed else "some claims FAIL") in out
    assert "report:" not in out  # --quiet keeps only the verdict
    if code == EXIT_CLAIMS_FAILED:
        assert_one_line_error(err)


def test_version(capsys):
    from arbitrary_time import __version__

    code, out, _ = run_cli(["--version"], capsys)
    assert code == EXIT_OK and __version__ in out


# --------------------------------------------------------------------------------------------
URDFS = sorted(project_robots_dir().glob("*.urdf"))


@pytest.mark.parametrize("urdf", URDFS, ids=[u.stem for u in URDFS])
def test_every_project_urdf_runs(urdf, tmp_path, capsys):
    code, _, err = run_cli(["--urdf", str(urdf), *SHORT, "--out", str(tmp_path)], capsys)
    assert code == EXIT_OK, err
    result = SimulationResult.load(tmp_path)
    for key in ("q", "dq", "tau", "tau_ext_hat"):
        assert np.all(np.isfinite(result[key]))


@pytest.mark.parametrize("robot", ["panda", "ur5", "kinova"])
def test_registered_arms_run_from_their_urdf(robot, tmp_path, capsys):
    from arbitrary_time.robots import resolve_robot

    _, path, _ = resolve_robot(robot)
    lock = ["--lock", "panda_finger_joint1", "panda_finger_joint2"] if robot == "panda" else []
    code, _, err = run_cli(["--urdf", str(path), *lock, *SHORT, "--environment", "contact",
                            "--out", str(tmp_path)], capsys)
    assert code == EXIT_OK, err
    result = SimulationResult.load(tmp_path)
    assert all(math.isfinite(x) for x in result["tau"].ravel())


# --------------------------------------------------------------------------------------------
def _subprocess(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    return subprocess.run([sys.executable, "-m", "arbitrary_time", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def test_subprocess_run_and_errors(tmp_path):
    ok = _subprocess(["--robot", "twolink", *SHORT, "--out", str(tmp_path / "o")], tmp_path)
    assert ok.returncode == EXIT_OK, ok.stderr
    bad = _subprocess(["--robot", "nope"], tmp_path)
    assert bad.returncode == EXIT_BAD_INPUT
    assert_one_line_error(bad.stderr)
    usage = _subprocess(["run", "--wat"], tmp_path)
    assert usage.returncode == EXIT_USAGE
    assert_one_line_error(usage.stderr)


def test_subprocess_interrupt_saves_partial_result(tmp_path):
    import signal
    import time

    out_dir = tmp_path / "int"
    log = tmp_path / "stderr.txt"
    with log.open("w") as err_file:
        proc = subprocess.Popen([sys.executable, "-m", "arbitrary_time", "--robot", "twolink",
                                 "--duration", "60", "--out", str(out_dir)], cwd=tmp_path,
                                stdout=subprocess.DEVNULL, stderr=err_file, text=True)
        deadline = time.monotonic() + 90
        stepping = re.compile(r"simulating twolink:.*\| *[1-9]")  # the bar counts steps
        while not stepping.search(log.read_text()) and time.monotonic() < deadline:
            time.sleep(0.2)  # wait until the loop runs (the bar is drawn before it)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
    err = log.read_text()
    assert proc.returncode == EXIT_INTERRUPTED, err
    assert "Traceback" not in err
    result = SimulationResult.load(out_dir)
    assert result.status == "interrupted"
    assert len(result["t"]) > 0
