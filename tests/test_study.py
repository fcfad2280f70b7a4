"""`atc-sim study`: the grid, the cell measurements, the outputs and --check."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from arbitrary_time.cli import main
from arbitrary_time.exceptions import EXIT_CLAIMS_FAILED, EXIT_OK, ConfigError, OutputError
from arbitrary_time.simulation import simulate
from arbitrary_time.study import run_study
from arbitrary_time.study.grid import (
    AXES,
    Cell,
    base_config,
    cell_config,
    cells,
    default_axes,
    settings,
)
from arbitrary_time.study.measure import E1_TARGET, cell_metrics


def test_grid_settings_vary_one_knob_at_a_time_plus_pairs():
    quick = settings(True)
    assert quick[0] == ()
    assert len(quick) == len(set(quick))
    singles = [s for s in quick if len(s) == 1]
    assert {s[0][0] for s in singles} == set(default_axes(True))
    pairs = [s for s in quick if len(s) == 2]
    assert pairs and all({a for a, _ in s} == {"control_period", "mass_error"} for s in pairs)
    full = cells(False)
    assert {c.controller for c in full} == {"arbitrary_time", "computed_torque"}
    assert len({c.name for c in full}) == len(full)


def test_cell_configs_reach_plant_sensor_and_rate():
    base = base_config("twolink", 1.0)
    by = {c.setting: c for c in cells(True) if c.variant == "AT / levant"}
    cfg = cell_config(by[(("mass_error", 20),)], base)
    assert cfg.plant["mass_scale"] == pytest.approx(1.2)
    assert cfg.observer_params["rate_source"] == "levant"
    cfg = cell_config(by[(("control_period", 1e-3),)], base)
    assert cfg.control_period == 1e-3 and cfg.plant_step == 1e-4
    cfg = cell_config(by[(("noise_dq", 1e-4),)], base)
    assert cfg.sensor["noise_dq"] == 1e-4


def test_cell_metrics_against_a_direct_computation(twolink):
    r = simulate(base_config("twolink", 3.5), model=twolink)
    m = cell_metrics(r)
    t = r["t"]
    err = np.linalg.norm(r["tau_ext_hat"] - r["tau_ext"], axis=1)
    active = np.abs(r["tau_ext"]) > 1e-9
    switched = t[1:][np.any(active[1:] != active[:-1], axis=1)]
    assert switched.size  # the spring engages or releases a joint in this run
    near = np.zeros(t.shape, dtype=bool)
    for ts in switched:
        near |= (t >= ts) & (t < ts + 0.02)
    keep = (t >= 1.0) & ~near
    assert m["force_rms"] == pytest.approx(float(np.sqrt(np.mean(err[keep] ** 2))), rel=1e-12)
    assert m["peak_torque"] == pytest.approx(float(np.abs(r["tau"]).max()))
    assert m["e1_target_s"] == E1_TARGET == 3.0
    assert m["holds"] and m["e1_settling_s"] < 1.5 and not m["diverged"]


def test_study_writes_table_json_report_and_figures(tmp_path):
    out = run_study(tmp_path / "s", quick=True, axes=("delay",), duration=1.5, workers=1)
    assert out.total == 8  # (nominal, delay = 1) x 4 observers x 1 controller
    rows = list(csv.DictReader(out.csv.open()))
    assert len(rows) == out.total
    data = json.loads(out.json.read_text())
    assert len(data["cells"]) == out.total and data["study"]["duration_s"] == 1.5
    assert out.failed == sum(row["holds"] == "False" for row in rows)
    by = {(c["variant"], c["setting"].get("delay", 0)): c for c in data["cells"]}
    assert by[("AT / backward_difference", 0)]["holds"]  # e1 settles at 1.26 s
    assert not by[("momentum", 0)]["holds"]  # its lagging estimate keeps e1 out of the band
    text = out.report.read_text()
    assert "momentum: holds nowhere" in text and "FAIL" in text
    for path in out.figures.values():
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ConfigError):
        run_study(tmp_path / "x", quick=True, axes=("no_such_axis",))
    folder = tmp_path / "s"  # one published unit, nothing left beside it
    assert json.loads((folder / ".published").read_text()) == sorted(
        p.name for p in folder.iterdir() if p.name != ".published")
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".s")) == [".s.lock"]


def test_study_into_a_folder_of_other_files_is_refused_before_any_run(tmp_path, monkeypatch):
    import arbitrary_time.study as study

    def no_runs(*args, **kwargs):
        raise AssertionError("a run started")

    monkeypatch.setattr(study, "run_jobs", no_runs)
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "draft.txt").write_text("mine")
    with pytest.raises(OutputError, match="draft.txt"):
        run_study(tmp_path / "notes", quick=True)
    assert (tmp_path / "notes" / "draft.txt").read_text() == "mine"


def test_study_check_exit_code(tmp_path, capsys):
    """1 s runs end before e1 can settle (1.24 s at best): every cell fails."""
    argv = ["study", "--quick", "--axes", "delay", "--duration", "1", "--workers", "1",
            "--quiet", "--out", str(tmp_path / "c")]
    assert main(argv) == EXIT_OK
    assert main(argv + ["--check"]) == EXIT_CLAIMS_FAILED
    assert "cells hold" in capsys.readouterr().out


def _claims_in(report: str) -> list[str]:
    """The report's lines from its summary to the list of every cell."""
    lines = report.splitlines()
    return lines[lines.index("## Summary"):lines.index("## Every cell")]


def test_report_claims_regenerate_from_the_csv(tmp_path):
    """The report's sentences read only the table: regenerated from study.csv they match,
    for a fresh study and for the committed ones in docs/study and docs/study_axes.
    """
    from arbitrary_time.study.outputs import claim_lines, from_csv

    out = run_study(tmp_path / "s", quick=True, axes=("encoder",), duration=0.5, workers=1)
    rows = from_csv(out.csv.read_text())
    assert claim_lines(rows) == _claims_in(out.report.read_text())
    assert all(r["horizon_limited"] for r in rows)  # 0.5 s < 3 × 3 s
    # the raw ṗ difference on a differenced 16-bit encoder: refused before the first step
    # by the simulator's sampling check, a FAIL of the study, not the end of it
    by = {(r["variant"], tuple(r["setting"].items())): r for r in rows}
    refused = by[("AT / backward_difference", (("encoder", 2 ** 16),))]
    assert refused["status"] == "refused" and not refused["holds"]
    assert by[("AT / levant", (("encoder", 2 ** 16),))]["status"] == "completed"
    assert [r["status"] for r in rows].count("refused") == 1
    assert "refused before the first step" in out.report.read_text()
    cell = next(c for c in json.loads(out.json.read_text())["cells"]
                if c["status"] == "refused")
    assert "levant_filtering" in cell["refusal"]  # the simulator's message names the fix
    assert "horizon-limited" in out.report.read_text()
    docs = Path(__file__).resolve().parent.parent / "docs"
    for page in ("study", "study_axes"):  # the quick grid; the named axes' full values
        rows = from_csv((docs / page / "study.csv").read_text())
        assert claim_lines(rows) == _claims_in((docs / page / "report.md").read_text())


def test_study_has_the_matched_momentum_observer_and_a_differenced_encoder():
    from arbitrary_time.study.grid import (
        AXES,
        QUICK_VARIANTS,
        Cell,
        base_config,
        matched_momentum_gain,
    )

    base = base_config("twolink", 1.0)
    gain = matched_momentum_gain(base)
    # K = ln(E0/ε)/T_o2 with E0 = ‖τ_ext(0)‖: the first-order decay enters the band at T_o2
    e0 = np.linalg.norm(simulate(base.replace(duration=2e-4, record_every=1))["tau_ext"][0])
    assert gain == pytest.approx(np.log(e0 / 1e-2) / 1.0)
    assert e0 * np.exp(-gain * 1.0) == pytest.approx(1e-2)
    assert "momentum / matched T_o2" in QUICK_VARIANTS
    config = cell_config(Cell((("encoder", 2 ** 16),), "momentum / matched T_o2",
                              "arbitrary_time"), base, gain)
    assert config.observer == "momentum" and config.observer_params["gain"] == gain
    assert config.sensor["velocity"] == "difference"
    assert AXES["encoder"].apply(base, 0) == base


def test_categorical_axes_run_in_the_full_grid_and_quick_only_when_named():
    """preset, velocity and engine: every value in the full grid, none in the default quick
    grid (it stays the grid of docs/study), their quick values when --axes names them.
    """
    named = ("preset", "velocity", "engine")
    assert all(AXES[a].categorical for a in named)
    assert not any(AXES[a].categorical for a in default_axes(True))
    assert set(default_axes(False)) == set(AXES) and not set(named) & set(default_axes(True))
    full = {dict(s).get(a) for s in settings(False) for a in named} - {None}
    assert full == {"drive_1khz", "drive_500hz", "difference", "lowpass", "levant", "kalman",
                    "mujoco"}
    assert settings(True, named) == [(), (("preset", "drive_1khz"),),
                                     (("velocity", "levant"),), (("engine", "mujoco"),)]
    assert Cell((("preset", "drive_1khz"),), "AT / levant", "arbitrary_time").name == \
        "AT-levant__arbitrary_time__preset=drive_1khz"


def test_categorical_axes_reach_the_preset_the_velocity_chain_and_the_engine():
    base = base_config("twolink", 1.0)
    cfg = cell_config(Cell((("preset", "drive_1khz"),), "AT / levant", "arbitrary_time"), base)
    assert (cfg.control_period, cfg.plant_step) == (1e-3, 1e-4)
    assert cfg.sensor["encoder_counts"] == 2 ** 20 and cfg.sensor["velocity"] == "difference"
    assert cfg.observer_params["rate_source"] == "levant"  # the variant's own ṗ source
    assert cfg.observer_params["phi_step"] == "exact"  # the preset's discretization
    cfg = cell_config(Cell((("preset", "drive_500hz"),), "momentum", "computed_torque"), base)
    assert cfg.control_period == 2e-3 and cfg.observer_params == {}
    for chain in ("difference", "lowpass", "levant", "kalman"):
        cfg = cell_config(Cell((("velocity", chain),), "AT / levant", "arbitrary_time"), base)
        assert cfg.sensor["velocity"] == chain and cfg.sensor["encoder_counts"] == 2 ** 20
        assert cfg.control_period == 1e-4
    cfg = cell_config(Cell((("engine", "mujoco"),), "AT / levant", "arbitrary_time"), base)
    assert cfg.plant["engine"] == "mujoco"
    nominal = cell_config(Cell((), "AT / levant", "arbitrary_time"), base)
    for name in ("preset", "velocity", "engine"):
        assert AXES[name].apply(nominal, AXES[name].nominal) == nominal


def test_named_axes_study_writes_names_into_the_csv_and_regenerates_its_claims(tmp_path):
    """A study of the preset and engine axes: the cells ran with them (the drive's 1 kHz loop
    records a sample per millisecond, the MuJoCo cell reports its engine), the CSV keeps the
    names and the report's sentences regenerate from it.
    """
    pytest.importorskip("mujoco")
    from arbitrary_time.study.outputs import claim_lines, from_csv

    out = run_study(tmp_path / "s", quick=True, axes=("preset", "engine"), duration=0.3,
                    workers=1)
    assert out.total == 12  # (nominal, drive_1khz, mujoco) x 4 observers
    rows = from_csv(out.csv.read_text())
    assert {tuple(r["setting"].items()) for r in rows} == {
        (), (("preset", "drive_1khz"),), (("engine", "mujoco"),)}
    assert claim_lines(rows) == _claims_in(out.report.read_text())
    text = out.report.read_text()
    assert "drive preset" in text and "MuJoCo" in text and "| observer | drive_1khz" not in text
    assert "| observer | ideal | drive_1khz |" in text
    assert "| observer | pinocchio | mujoco |" in text


def test_engine_axis_without_mujoco(monkeypatch):
    """Named without MuJoCo: refused before any run (exit 3, the install command); in the
    default full grid: left out and recorded as skipped.
    """
    import arbitrary_time.mujoco_plant as mujoco_plant
    from arbitrary_time.study import _runnable_axes

    def missing():
        raise ConfigError("engine = 'mujoco' needs MuJoCo; install it with: pip", "plant")

    monkeypatch.setattr(mujoco_plant, "import_mujoco", missing)
    with pytest.raises(ConfigError, match="install"):
        _runnable_axes(True, ("engine",))
    names, skipped = _runnable_axes(False, None)
    assert "engine" not in names and "preset" in names and "install" in skipped["engine"]
    assert _runnable_axes(True, None) == (default_axes(True), {})
