"""User-defined external torques and references: plain functions, validated like every block."""

from __future__ import annotations

import numpy as np
import pytest

import arbitrary_time as at
from arbitrary_time.config import SimulationConfig
from arbitrary_time.exceptions import ConfigError, SimulationDiverged
from arbitrary_time.simulation import simulate
from arbitrary_time.user_functions import allow_imports, load_function


def sine_push(t, q, dq):
    """Importable by path (tests/ is on sys.path under pytest): a sine torque on joint 2."""
    return np.array([0.0, 2.0 * np.sin(2 * np.pi * t)])


def slow_wave(t):
    w = 2 * np.pi * 0.5
    return (np.array([0.3 * np.sin(w * t), 0.0]), np.array([0.3 * w * np.cos(w * t), 0.0]),
            np.array([-0.3 * w * w * np.sin(w * t), 0.0]))


def test_a_function_is_the_true_external_torque(twolink):
    r = simulate(SimulationConfig(duration=0.2), model=twolink, environment=sine_push)
    expected = np.array([sine_push(t, q, dq) for t, q, dq in zip(r.t, r.q, r.dq)])
    np.testing.assert_array_equal(r.tau_ext, expected)
    assert r.metadata["config"]["environment"] == "function"
    assert r.metadata["user_functions"]["environment"] == {
        "function": "test_user_functions:sine_push", "reimportable": True}


def test_a_function_is_the_reference(twolink):
    r = simulate(SimulationConfig(duration=0.2), model=twolink, reference=slow_wave)
    np.testing.assert_allclose(r.q_d, np.array([slow_wave(t)[0] for t in r.t]), rtol=0,
                               atol=1e-15)
    np.testing.assert_allclose(r.dq_d, np.array([slow_wave(t)[1] for t in r.t]), rtol=0,
                               atol=1e-15)


def test_the_import_path_form_reproduces_the_run(twolink):
    direct = simulate(SimulationConfig(duration=0.1), model=twolink, environment=sine_push,
                      reference=slow_wave)
    with allow_imports():
        again = simulate(SimulationConfig.from_mapping(direct.metadata["config"]), model=twolink)
    for key in direct.keys():
        np.testing.assert_array_equal(direct[key], again[key], err_msg=key)


def test_a_lambda_is_recorded_as_not_reimportable(twolink):
    r = simulate(SimulationConfig(duration=0.01), model=twolink,
                 environment=lambda t, q, dq: -0.5 * dq)
    assert r.metadata["user_functions"]["environment"]["reimportable"] is False
    assert at.torque_function(twolink, lambda t, q, dq: [0.0, 0.0]).nv == 2


@pytest.mark.parametrize("fn, message", [
    (lambda t, q, dq: np.zeros(3), r"shape \(3,\); expected \(2,\)"),
    (lambda t, q, dq: [np.nan, 0.0], "not finite"),
    (lambda t, q, dq: "push", "not 2 numbers"),
])
def test_bad_torque_functions_are_refused_before_the_run(twolink, fn, message):
    with pytest.raises(ConfigError, match=message):
        simulate(SimulationConfig(duration=0.01), model=twolink, environment=fn)


@pytest.mark.parametrize("fn, message", [
    (lambda t: np.zeros(2), r"must return \(q_d, dq_d, ddq_d\)"),
    (lambda t: (np.zeros(2), np.zeros(2), np.zeros(5)), r"ddq_d .* shape \(5,\)"),
    (lambda t: (np.zeros(2), [np.inf, 0], np.zeros(2)), "dq_d .* not finite"),
])
def test_bad_reference_functions_are_refused(twolink, fn, message):
    with pytest.raises(ConfigError, match=message):
        at.reference_function(twolink, fn)


def test_a_torque_that_blows_up_mid_run_stops_as_diverged(twolink):
    def blows_up(t, q, dq):
        return np.array([np.inf if t >= 0.005 else 0.0, 0.0])

    with pytest.raises(SimulationDiverged) as info:
        simulate(SimulationConfig(duration=0.02), model=twolink, environment=blows_up)
    # the plant's RK4 stages call the function inside a period too, so dq may blow up first
    assert info.value.variable in ("tau_ext", "dq", "q")
    assert 0.004 <= info.value.time <= 0.0051
    assert info.value.result.status == "diverged" and info.value.result.n_samples >= 4


@pytest.mark.parametrize("path, message", [
    ("no_colon", "must be written 'module:name'"), ("no_such_module_xyz:f", "cannot import"),
    ("math:no_such_name", "cannot import"), ("math:pi", "not callable")])
def test_bad_import_paths(path, message):
    with allow_imports(), pytest.raises(ConfigError, match=message):
        load_function(path, "environment.function")


def test_function_environment_without_a_function_is_a_config_error(twolink):
    with pytest.raises(ConfigError, match="needs environment_params.function"):
        simulate(SimulationConfig(duration=0.01, environment="function"), model=twolink)
