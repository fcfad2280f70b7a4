"""Identification: base parameters, friction, consistency, excitation, bad recordings, loop."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from arbitrary_time.exceptions import ConfigError
from arbitrary_time.identification.base_parameters import model_base_parameters
from arbitrary_time.identification.consistency import (
    constrained_quadratic,
    is_consistent,
    nearest_consistent,
    pseudo_inertia,
)
from arbitrary_time.identification.excitation import design
from arbitrary_time.identification.friction import read_friction
from arbitrary_time.identification.identify import IdentifySettings, identify
from arbitrary_time.identification.outputs import write_identification
from arbitrary_time.identification.regressor import (
    inertial_parameter_names,
    inertial_regressor,
    standard_parameters,
)
from arbitrary_time.plant_model import PlantParams, build_plant

PLANT = {"mass_scale": [1.2], "viscous_friction": [0.3], "coulomb_friction": [0.5]}
RATE = 1000.0  # [Hz]


@pytest.fixture(scope="module")
def trajectory(twolink):
    """An optimized 2-link excitation (one 10 s period) and its condition number."""
    return design(twolink, period=10.0, harmonics=4, samples=80, iterations=15)


def plant_csv(model, traj, path: Path, duration: float = 10.0, columns=None,
              noise: float = 0.0) -> Path:
    """A CSV log of the [plant] arm driven along ``traj``: τ by the plant's inverse dynamics
    minus its friction (ideal sensing), sampled at RATE.
    """
    plant, friction = build_plant(model, PlantParams.from_mapping(PLANT))
    t = np.arange(int(duration * RATE) + 1) / RATE
    q, dq, ddq = traj.sample(t)
    data = plant.model.createData()
    tau = np.array([pin.rnea(plant.model, data, q[k], dq[k], ddq[k]) for k in range(len(t))])
    tau -= friction.torque(dq)
    q = q + noise * np.random.default_rng(0).normal(size=q.shape)
    names = columns or model.joint_names
    header = ["t", *(f"q.{n}" for n in names), *(f"tau.{n}" for n in names)]
    out = io.StringIO()
    out.write(",".join(header) + "\n")
    np.savetxt(out, np.column_stack([t, q, tau]), delimiter=",", fmt="%.17g")
    path.write_text(out.getvalue())
    return path


def true_base(model, result):
    plant, _ = build_plant(model, PlantParams.from_mapping(PLANT))
    return result.base.E @ standard_parameters(plant)


def test_base_parameters_reproduce_the_regressor(twolink, panda):
    """W θ = W_B β for any θ on fresh samples; the 2-link arm has 6 base parameters."""
    rng = np.random.default_rng(3)
    for model, count in ((twolink, 6), (panda, None)):
        base = model_base_parameters(model)
        if count is not None:
            assert base.count == count
        q = np.array([model.random_configuration(rng) for _ in range(20)])
        Y = inertial_regressor(model, q, rng.normal(size=(20, model.nv)),
                               rng.normal(size=(20, model.nv))).reshape(20 * model.nv, -1)
        theta = rng.normal(size=Y.shape[1])
        np.testing.assert_allclose(Y @ theta, Y[:, base.independent] @ (base.E @ theta),
                                   atol=1e-9 * np.abs(Y @ theta).max())
        assert len(base.regrouping()) == base.count
    assert len(inertial_parameter_names(twolink)) == 20


def test_consistency_is_the_pseudo_inertia_and_the_fit_stays_inside():
    """J(θ) matches Pinocchio's; the barrier fit returns the unconstrained minimum when it is
    consistent and a consistent body on the boundary's side when it is not.
    """
    rng = np.random.default_rng(1)
    theta = sum(pin.Inertia(float(m), rng.normal(size=3), np.zeros((3, 3)))
                .toDynamicParameters() for m in rng.uniform(0.1, 2.0, 6))
    np.testing.assert_allclose(pseudo_inertia(theta), pin.PseudoInertia.FromDynamicParameters(
        theta).toMatrix(), atol=1e-12)
    assert is_consistent(theta)
    H = np.diag(rng.uniform(1.0, 3.0, 10))
    x, _ = constrained_quadratic(H, H @ theta, 1, nearest_consistent(0.5 * theta), gap=1e-12)
    np.testing.assert_allclose(x, theta, atol=1e-5)
    bad = theta.copy()
    bad[4] = -1.0  # a negative moment: the unconstrained minimum is not a body
    assert not is_consistent(bad)
    x, _ = constrained_quadratic(H, H @ bad, 1, nearest_consistent(bad), gap=1e-12)
    assert is_consistent(x, rtol=1e-9) and np.linalg.norm(x - bad) < np.linalg.norm(theta - bad)


def test_excitation_rests_at_both_ends_within_limits(twolink, trajectory):
    traj, cond = trajectory
    assert cond < 100
    q, dq, ddq = traj.sample(np.array([0.0, 10.0]))
    np.testing.assert_allclose(dq, 0.0, atol=1e-12)
    np.testing.assert_allclose(ddq, 0.0, atol=1e-12)
    t = np.linspace(0, 10, 2001)
    q, dq, _ = traj.sample(t)
    assert np.all(q >= twolink.lower_limit) and np.all(q <= twolink.upper_limit)
    assert np.all(np.abs(dq) <= np.asarray(twolink.model.velocityLimit))


def test_two_link_base_parameters_within_one_percent(twolink, trajectory, tmp_path):
    """Ideal sensing: every base parameter and friction coefficient within 1 %."""
    csv = plant_csv(twolink, trajectory[0], tmp_path / "log.csv")
    result = identify(twolink, csv, IdentifySettings())
    true = true_base(twolink, result)
    est = result.estimate.x_ls[:result.base.count]
    big = np.abs(true) > 1e-6
    assert np.all(np.abs(est[big] - true[big]) <= 0.01 * np.abs(true[big]))
    assert np.all(np.abs(est[~big]) < 1e-3)
    np.testing.assert_allclose(result.friction.viscous, 0.3, rtol=0.01)
    np.testing.assert_allclose(result.friction.coulomb, 0.5, rtol=0.01)
    np.testing.assert_allclose(result.estimate.x_consistent[:result.base.count], est,
                               atol=1e-3)


def test_outputs_pass_the_check_and_reload(twolink, trajectory, tmp_path):
    csv = plant_csv(twolink, trajectory[0], tmp_path / "log.csv")
    out = write_identification(identify(twolink, csv), tmp_path / "id")
    names = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert names == ["friction.toml", "identification.json", "model.urdf", "torque.csv",
                     "torque.png"]
    from arbitrary_time.identification.in_loop import load_identified

    model, friction = load_identified(out, twolink)
    assert np.allclose(friction.viscous, 0.3, rtol=0.01)
    assert all(model.model.inertias[j].mass > 0 for j in range(1, model.model.njoints))
    assert read_friction(out / "friction.toml", twolink.joint_names).coulomb.shape == (2,)


@pytest.mark.parametrize("problem, message", [
    ("nan", "NaN"), ("short", "too short"), ("still", "never move"),
    ("names", "mismatched joint names"), ("saturated", "saturated"),
    ("not_exciting", "not exciting"),
])
def test_bad_recordings_are_refused_before_any_fit(twolink, trajectory, tmp_path, problem,
                                                   message):
    traj = trajectory[0]
    if problem == "names":
        csv = plant_csv(twolink, traj, tmp_path / "log.csv", columns=("a", "b"))
    elif problem == "short":
        csv = plant_csv(twolink, traj, tmp_path / "log.csv", duration=0.5)
    else:
        csv = plant_csv(twolink, traj, tmp_path / "log.csv")
        lines = csv.read_text().splitlines()
        rows = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
        if problem == "nan":
            rows[50, 3] = np.nan
        elif problem == "still":
            rows[:, 2] = 0.3
        elif problem == "saturated":
            rows[100:200, 3] = 1000.0  # the URDF's effort limit
        elif problem == "not_exciting":
            rows[:, 1] = 0.2 * np.sin(2 * np.pi * 0.1 * rows[:, 0])
            rows[:, 2] = 0.2 * np.sin(2 * np.pi * 0.1 * rows[:, 0])
        out = io.StringIO()
        out.write(lines[0] + "\n")
        np.savetxt(out, rows, delimiter=",", fmt="%.17g")
        csv.write_text(out.getvalue())
    from arbitrary_time.cli import main

    target = tmp_path / "id"
    assert main(["identify", str(csv), "--robot", "twolink", "--out", str(target)]) == 3
    assert not target.exists()
    with pytest.raises(ConfigError, match=message):
        identify(twolink, csv)


@pytest.mark.slow
def test_identified_friction_is_compensated_not_estimated(twolink, tmp_path):
    """A model that knows the plant's friction: the observer no longer reports it as contact."""
    from arbitrary_time.simulation import simulate

    folder = tmp_path / "id"
    folder.mkdir()
    folder.joinpath("model.urdf").write_text(twolink.urdf_text)
    folder.joinpath("friction.toml").write_text(
        'coulomb_velocity = 0.001\n[joints.joint1]\nviscous = 0.3\ncoulomb = 0.5\n'
        '[joints.joint2]\nviscous = 0.3\ncoulomb = 0.5\n')
    plant = {"viscous_friction": [0.3], "coulomb_friction": [0.5]}
    errors = {}
    for key, identified in (("nominal", ""), ("identified", str(folder))):
        result = simulate(robot="twolink", reference="paper", environment="none",
                          duration=3.0, plant=plant, identified=identified)
        after = result["t"] >= 1.0  # T_o2
        errors[key] = float(np.median(np.linalg.norm(result["tau_ext_hat"][after], axis=1)))
        if identified:
            assert result.metadata["identified"]["friction"]["viscous"] == [0.3, 0.3]
    assert errors["nominal"] > 0.3
    assert errors["identified"] < 0.01 * errors["nominal"]


@pytest.mark.slow
def test_figaroh_finds_the_same_base_parameters(twolink, trajectory, tmp_path):
    """FIGAROH's QR (optional extra) on our equations: same count, same predicted torques."""
    qr = pytest.importorskip("figaroh.tools.qrdecomposition")
    csv = plant_csv(twolink, trajectory[0], tmp_path / "log.csv")
    result = identify(twolink, csv)
    eq = result.fit.eq
    names = [*result.base.names, *result.estimate.names[result.base.count:]]
    W_b, params = qr.QRDecomposer().decompose_with_pivoting(eq.y, np.hstack([eq.Y, eq.F]),
                                                            names)
    assert len(params) == len(result.estimate.names)
    theirs = W_b @ np.array(list(params.values()))
    # ours is weighted LS, FIGAROH's ordinary LS: on exact data both fit to ~1e-5 N m
    np.testing.assert_allclose(theirs, result.fit.predicted_ls.reshape(-1)[eq.rows], atol=1e-4)


def test_excite_writes_a_config_run_takes_as_is(tmp_path, capsys):
    from arbitrary_time.cli import main
    from arbitrary_time.config import load_config_file
    from arbitrary_time.simulation import build_simulator

    out = tmp_path / "excite"
    assert main(["excite", "--robot", "twolink", "--duration", "20", "--period", "10",
                 "--harmonics", "3", "--iterations", "2", "--out", str(out)]) == 0
    assert "condition number" in capsys.readouterr().out
    config = load_config_file(out / "config.toml")
    assert config.reference == "csv" and config.environment == "none" and not config.admittance
    simulator = build_simulator(config)
    q_d, dq_d, _ = simulator.reference.sample(np.array([0.0, 10.0, 19.999]))
    np.testing.assert_allclose(dq_d, 0.0, atol=1e-3)  # at rest at every period
    assert main(["excite", "--robot", "twolink", "--duration", "15", "--period", "10",
                 "--out", str(tmp_path / "x")]) == 3


@pytest.mark.slow
def test_closed_loop_run_folder_recovers_the_plant(twolink, trajectory, tmp_path):
    """The whole chain on the simulator: excite -> run (plant mismatch) -> identify the run
    folder: every base parameter within 1 %, b and f_c within 1 %.
    """
    from arbitrary_time.config import SimulationConfig, load_config_file
    from arbitrary_time.identification.excite_output import (
        excitation_config,
        write_excitation,
    )
    from arbitrary_time.simulation import simulate

    folder = tmp_path / "excite"
    write_excitation(folder, excitation_config(SimulationConfig(robot="twolink"), 10.0),
                     trajectory[0], twolink.joint_names)
    config = load_config_file(folder / "config.toml").replace(plant=PLANT)
    simulate(config).save(tmp_path / "run")
    result = identify(twolink, tmp_path / "run")
    true = true_base(twolink, result)
    est = result.estimate.x_ls[:result.base.count]
    big = np.abs(true) > 1e-6
    assert np.all(np.abs(est[big] - true[big]) <= 0.01 * np.abs(true[big]))
    np.testing.assert_allclose(result.friction.viscous, 0.3, rtol=0.01)
    np.testing.assert_allclose(result.friction.coulomb, 0.5, rtol=0.01)


def test_a_drive_preset_run_is_identified_from_its_measured_signals(twolink, trajectory,
                                                                    tmp_path):
    """Under ``[sensor] preset = "drive_1khz"`` a run folder holds the plant's true q and the
    measured q_meas (20-bit counts) / dq_meas (encoder difference); the recording is the
    measured one, the signals a real log would hold.
    """
    from arbitrary_time.config import SimulationConfig, load_config_file
    from arbitrary_time.identification.excite_output import (
        excitation_config,
        write_excitation,
    )
    from arbitrary_time.identification.recording import joint_coordinates, read_recording
    from arbitrary_time.results import SimulationResult
    from arbitrary_time.simulation import simulate

    folder = tmp_path / "excite"
    write_excitation(folder, excitation_config(SimulationConfig(robot="twolink"), 2.0),
                     trajectory[0], twolink.joint_names)
    config = load_config_file(folder / "config.toml").replace(
        plant=PLANT, sensor={"preset": "drive_1khz"})
    simulate(config).save(tmp_path / "run")
    saved = SimulationResult.load(tmp_path / "run")
    rec = read_recording(tmp_path / "run", twolink)
    quantum = 2 * np.pi / 2**20
    assert np.max(np.abs(saved["q_meas"] - saved["q"])) > 0.1 * quantum  # they differ
    np.testing.assert_array_equal(rec.theta, joint_coordinates(twolink, saved["q_meas"]))
    np.testing.assert_array_equal(rec.dq, saved["dq_meas"])
    assert not np.allclose(rec.dq, saved["dq"], rtol=0, atol=1e-9)
