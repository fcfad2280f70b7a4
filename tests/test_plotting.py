"""Results people can analyse: named accessors, to_pandas, `atc-sim export --csv`, `atc-sim plot`
and the figure files (image + the data behind it as CSV, log floors stated on the figure).
"""

from __future__ import annotations

import csv

import matplotlib
import numpy as np
import pytest

from arbitrary_time import SimulationResult, simulate
from arbitrary_time.cli import main
from arbitrary_time.exceptions import EXIT_OK, EXIT_USAGE, ConfigError
from arbitrary_time.figure_files import figure_rows, log_floor, save_figure

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


@pytest.fixture(scope="module")
def panda_run(tmp_path_factory):
    result = simulate(robot="panda", environment="contact", duration=0.05)
    out = tmp_path_factory.mktemp("run")
    result.save(out)
    return result, out


def test_every_signal_is_an_attribute(panda_run):
    result, _ = panda_run
    for key in result.keys():
        assert getattr(result, key) is result[key]
    assert result.tau_ext_hat.shape == (result.n_samples, 7)
    assert "tau_ext_hat" in dir(result)
    with pytest.raises(AttributeError, match="recorded signals: .*tau_ext_hat"):
        result.tau_hat


def test_metadata_names_joints_and_units(panda_run):
    result, out = panda_run
    signals = SimulationResult.load(out).signals
    assert signals["q"]["columns"] == [f"panda_joint{i}" for i in range(1, 8)]
    assert signals["q"]["units"] == ["rad"] * 7
    assert signals["tau_ext_hat"]["units"] == ["N m"] * 7
    assert signals["f_ext"] == {"columns": ["x", "y", "z"], "units": ["N"] * 3,
                                "description": "contact force (world frame)"}
    assert signals["t"]["units"] == ["s"]


def test_continuous_joint_columns(twolink_continuous):
    result = simulate(robot="twolink_continuous", duration=0.002)
    assert result.signals["q"]["columns"][:2] == ["joint1.cos", "joint1.sin"]
    assert result.signals["dq"]["units"] == ["rad/s", "rad/s"]


def test_to_pandas(panda_run):
    result, _ = panda_run
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ConfigError, match="needs pandas"):
            result.to_pandas()
        return
    frame = result.to_pandas()
    np.testing.assert_array_equal(frame.index.to_numpy(), result.t)
    np.testing.assert_array_equal(frame["q.panda_joint3"].to_numpy(), result.q[:, 2])
    assert frame.attrs["units"]["tau.panda_joint1"] == "N m"


def test_export_csv_reads_back_bit_for_bit(panda_run, tmp_path, capsys):
    result, out = panda_run
    assert main(["export", str(out), "--csv", "--out", str(tmp_path)]) == EXIT_OK
    with (tmp_path / "result.csv").open() as fh:
        header = next(csv.reader(fh))
    data = np.loadtxt(tmp_path / "result.csv", delimiter=",", skiprows=1)
    assert header[0] == "t" and data.shape == (result.n_samples, len(header))
    np.testing.assert_array_equal(data[:, 0], result.t)
    for j in range(7):
        np.testing.assert_array_equal(data[:, header.index(f"tau_ext_hat.panda_joint{j + 1}")],
                                      result.tau_ext_hat[:, j])
    np.testing.assert_array_equal(data[:, header.index("f_ext.z")], result.f_ext[:, 2])
    with (tmp_path / "result.units.csv").open() as fh:
        units = {row["column"]: row["unit"] for row in csv.DictReader(fh)}
    assert list(units) == header and units["q.panda_joint1"] == "rad"
    assert main(["export", str(out)]) == EXIT_USAGE  # a format must be named


@pytest.mark.parametrize("fmt, magic", [("png", b"\x89PNG"), ("svg", b"<?xml"),
                                        ("pdf", b"%PDF")])
def test_plot_every_standard_figure(panda_run, tmp_path, fmt, magic, capsys):
    _, out = panda_run
    assert main(["plot", str(out), "--format", fmt, "--out", str(tmp_path)]) == EXIT_OK
    for name in ("tracking", "force", "torque", "convergence", "gain"):
        assert (tmp_path / f"{name}.{fmt}").read_bytes()[:len(magic)] == magic, name
        with (tmp_path / f"{name}.csv").open() as fh:
            rows = list(csv.DictReader(fh))
        assert any(r["kind"] == "line" for r in rows), name
    with (tmp_path / "convergence.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    bands = {float(r["y"]) for r in rows if r["kind"] == "hline"}
    assert {1e-3, 1e-2} <= bands  # e1 / s_ec and force-error bands are drawn and saved
    assert any(r["kind"] == "vline" for r in rows)  # the designed bounds


def test_figure_csv_holds_the_plotted_values_and_log_floor_is_stated(tmp_path):
    fig, ax = plt.subplots()
    t = np.linspace(0, 1, 11)
    y = 10.0 ** -np.arange(11)  # down to 1e-10
    ax.semilogy(t, y, label="decay")
    ax.axhline(1e-3)
    ax.set_title("panel A")
    log_floor(ax, 1e-6)
    rows = figure_rows(fig)
    assert [r[4] for r in rows if r[2] == "line"] == list(y)  # true values, not clipped
    path = save_figure(fig, tmp_path / "f", "svg")
    assert path.suffix == ".svg"
    text = path.read_text()
    assert "4 points below 1e-06 off the axis" in text  # 1e-7 ... 1e-10
    with (tmp_path / "f.csv").open() as fh:
        saved = list(csv.DictReader(fh))
    assert float(saved[-2]["y"]) == 1e-10 and saved[0]["panel"] == "panel A"
    assert saved[-1]["kind"] == "hline" and float(saved[-1]["y"]) == 1e-3
