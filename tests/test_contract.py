"""Contract tests over every registered block (dm_control suite_test style).

A newly registered observer, controller, environment or reference is tested here without new
code (the cases come from the registries, with every parameter choice and switch): shapes and
finiteness over a short closed loop on three arms, a repr that names its parameters, range
checks that raise ParameterError naming the parameter, and unknown keys
that raise ConfigError listing the valid ones.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from arbitrary_time.config import SimulationConfig
from arbitrary_time.controllers import (
    ADMITTANCE_MODELS,
    CONTROLLERS,
    AdmittanceModel,
    make_admittance,
)
from arbitrary_time.environments import ENVIRONMENTS
from arbitrary_time.exceptions import ConfigError, ParameterError
from arbitrary_time.observers import OBSERVERS, RATE_SOURCES
from arbitrary_time.references import REFERENCES
from arbitrary_time.results import REQUIRED_KEYS
from arbitrary_time.simulation import build_simulator, simulate
from arbitrary_time.testing import block_cases, case_id

ROBOTS = ["twolink", "panda", "twolink_continuous"]
H = 1e-4  # [s]
DURATION = 0.05  # [s] 500 control periods

# Every registered block with every parameter choice and switch, from the registries.
OBSERVER_CASES = block_cases(OBSERVERS)
CONTROLLER_CASES = block_cases(CONTROLLERS)
ENVIRONMENT_CASES = [(name, {**ENVIRONMENTS[name].contract_params, **params})
                     for name, params in block_cases(ENVIRONMENTS)]
REFERENCE_NAMES = list(REFERENCES)

# Numeric parameters allowed any finite value: signed positions, directions and torques.
SIGNED = {"qe", "point", "normal", "offset", "torque", "phase", "center", "force", "posture",
          "points", "end", "toward"}


def test_cases_cover_the_registries():
    assert {n for n, _ in OBSERVER_CASES} == set(OBSERVERS)
    assert {n for n, _ in CONTROLLER_CASES} == set(CONTROLLERS)
    assert {n for n, _ in ENVIRONMENT_CASES} == set(ENVIRONMENTS)
    assert {p.get("rate_source", "backward_difference") for n, p in OBSERVER_CASES
            if n == "arbitrary_time"} == set(RATE_SOURCES)


def write_csv(path, model, duration=0.1):
    """A smooth trajectory file about the home posture (21 knots over ``duration``)."""
    t = np.linspace(0.0, duration, 21)
    center = model.difference(model.home(), model.neutral())
    theta = center + 0.1 * np.sin(2 * np.pi * np.outer(t, 1.0 + np.arange(model.nv)))
    rows = ["t," + ",".join(f"theta_{i + 1}" for i in range(model.nv))]
    rows += [",".join(repr(float(v)) for v in (ti, *th)) for ti, th in zip(t, theta)]
    path.write_text("\n".join(rows) + "\n")
    return str(path)


def user_function(kind, model):
    """A user's torque fn(t, q, dq) or reference fn(t) sized for ``model`` (the environment
    also runs from its contract_params, an example function by import path).
    """
    if kind == "environment":
        return lambda t, q, dq: 0.5 * np.sin(20 * t + np.arange(model.nv)) - 0.1 * dq
    center = model.difference(model.home(), model.neutral())
    w = 2 * np.pi * (1.0 + np.arange(model.nv))
    return lambda t: (center + 0.1 * np.sin(w * t), 0.1 * w * np.cos(w * t),
                      -0.1 * w ** 2 * np.sin(w * t))


def write_pose_csv(path, duration=0.1):
    """A 1 cm line of tool positions, absolute (21 knots over ``duration``)."""
    t = np.linspace(0.0, duration, 21)
    rows = ["t,x,y,z"] + [f"{float(ti)!r},{0.3 + 0.1 * float(ti)!r},0.0,0.5" for ti in t]
    path.write_text("\n".join(rows) + "\n")
    return str(path)


def check_run(sim, r):
    """Shapes of every recorded signal and finiteness of every array."""
    model = sim.model
    nq, nv = model.nq, model.nv
    n = len(r.t)
    assert r.status == "completed"
    assert n == math.ceil(sim.n_steps / sim.record_every) and n > 0
    for key in REQUIRED_KEYS:
        assert key in r
    shapes = {"t": (n,), "q": (n, nq), "dq": (n, nv), "q_d": (n, nq), "dq_d": (n, nv),
              "q_r": (n, nq), "dq_r": (n, nv), "tau": (n, nv), "tau_ext": (n, nv),
              "tau_ext_hat": (n, nv), "e1": (n, nv)}
    blocks = (sim.observer, sim.controller, sim.admittance, sim.environment)
    for block in blocks + ((sim.wrench,) if sim.wrench is not None else ()):
        for name in block.signals.recorded:
            s = block.signals.slices[name]
            shapes.setdefault(name, (n, s.stop - s.start))
    for key, shape in shapes.items():
        assert r[key].shape == shape, (key, r[key].shape, shape)
    for key in r.keys():
        assert r[key].dtype == np.float64, key
        assert np.all(np.isfinite(r[key])), key


def run_short(model, **overrides):
    functions = {kind: user_function(kind, model) for kind in ("reference",)
                 if overrides.get(kind) == "function"}
    for kind in functions:
        del overrides[kind]
    cfg = SimulationConfig(robot=model.name, duration=DURATION, control_period=H,
                           record_every=5, **overrides)
    sim = build_simulator(cfg, model=model, **functions)
    return sim, sim.run()


# --- short closed loops -------------------------------------------------------------------
@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("name,params", OBSERVER_CASES, ids=map(case_id, OBSERVER_CASES))
def test_observer_closed_loop(request, robot, name, params):
    model = request.getfixturevalue(robot)
    sim, r = run_short(model, observer=name, observer_params=params)
    check_run(sim, r)
    obs = sim.observer
    out = obs.update(model.neutral(), np.zeros(model.nv), np.zeros(model.nv),
                     tau_ext=np.zeros(model.nv))
    assert out.shape == (model.nv,) and np.all(np.isfinite(out))


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("name,params", CONTROLLER_CASES,
                         ids=map(case_id, CONTROLLER_CASES))
def test_controller_closed_loop(request, robot, name, params):
    model = request.getfixturevalue(robot)
    sim, r = run_short(model, controller=name, controller_params=params)
    check_run(sim, r)
    q = model.home()
    tau = sim.controller.update(q, np.zeros(model.nv), q, np.zeros(model.nv),
                                np.zeros(model.nv), np.zeros(model.nv))
    assert tau.shape == (model.nv,) and np.all(np.isfinite(tau))
    # At rest on the reference with no force estimate, every law is pure gravity compensation.
    np.testing.assert_allclose(tau, model.terms(q, np.zeros(model.nv)).G, atol=1e-9)


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("name,params", ENVIRONMENT_CASES,
                         ids=map(case_id, ENVIRONMENT_CASES))
def test_environment_closed_loop(request, robot, name, params):
    model = request.getfixturevalue(robot)
    # Start at home: the plane then sits 1 cm inside the tool, so the contact acts at t = 0.
    sim, r = run_short(model, environment=name, environment_params=params,
                       q0=tuple(model.home()))
    check_run(sim, r)
    out = np.full(model.nv, np.nan)
    sim.environment.torque(0.02, model.home(), np.zeros(model.nv), out)
    assert np.all(np.isfinite(out))
    if name != "none":
        assert np.abs(r["tau_ext"]).max() > 0, "the environment never acted"


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("name", REFERENCE_NAMES)
def test_reference_closed_loop(request, tmp_path, robot, name):
    model = request.getfixturevalue(robot)
    params = {"path": write_csv(tmp_path / "ref.csv", model)} if name == "csv" else \
        {"path": write_pose_csv(tmp_path / "poses.csv")} if name == "pose_csv" else {}
    if name == "paper" and model.nv != 2:
        with pytest.raises(ConfigError, match="2-joint"):
            run_short(model, reference=name, reference_params=params)
        return
    task = {"admittance_model": "task"} if REFERENCES[name].task_space else {}
    sim, r = run_short(model, reference=name, reference_params=params, **task)
    check_run(sim, r)
    q, dq, ddq = sim.reference.sample(np.linspace(0, DURATION, 7))
    assert q.shape == (7, model.nq) and dq.shape == (7, model.nv) and ddq.shape == (7, model.nv)
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(dq)) and np.all(np.isfinite(ddq))


# --- block construction: repr, ranges, unknown keys -----------------------------------------
def _blocks(model, tmp_path):
    """(kind, name, Params class, factory(params) -> block) for every registered block."""
    out = []
    for name, cls in OBSERVERS.items():
        out.append(("observer", name, cls.Params, lambda p, c=cls: c(model, H, p)))
    for name, cls in CONTROLLERS.items():
        out.append(("controller", name, cls.Params, lambda p, c=cls: c(model, H, p)))
    for name, cls in ENVIRONMENTS.items():
        fn = {"fn": user_function("environment", model)} if name == "function" else {}
        out.append(("environment", name, cls.Params, lambda p, c=cls, f=fn: c(model, p, **f)))
    csv_path = write_csv(tmp_path / "blocks.csv", model)
    for name, cls in REFERENCES.items():
        if name == "paper" and model.nv != 2:
            continue
        base = {"path": csv_path} if name == "csv" else \
            {"path": write_pose_csv(tmp_path / "poses.csv")} if name == "pose_csv" else {}
        fn = {"fn": user_function("reference", model)} if name == "function" else {}
        out.append(("reference", name, cls.Params,
                    lambda p, c=cls, b=base, f=fn: c(model, {**b, **(p or {})}, **f)))
    for name, cls in ADMITTANCE_MODELS.items():
        out.append(("admittance", name, cls.Params,
                    lambda p, n=name: make_admittance(n, model, H, p)))
    return out


def _bad_values(field: dataclasses.Field):
    """Values outside a field's declared range (for a tuple field, as a 1-tuple)."""
    meta, default = field.metadata, field.default
    if meta.get("choices"):
        return ["bogus"]
    if isinstance(default, bool):
        return [1, "yes"]
    if isinstance(default, str):
        return []  # free strings (paths, frame names) are checked where they are used
    bad = {"positive": [0.0, -1.0], "nonneg": [-1e-9, -1.0], "open01": [0.0, 1.0, -0.5, 1.5],
           "open0half": [0.0, 0.6], "any": []}[meta["check"]]
    bad = bad + [math.nan, math.inf, "abc"]
    return [(v,) for v in bad] if isinstance(default, tuple) else bad


@pytest.mark.parametrize("robot", ROBOTS)
def test_repr_names_every_parameter(request, tmp_path, robot):
    model = request.getfixturevalue(robot)
    for kind, name, params_cls, make in _blocks(model, tmp_path):
        block = make(None)
        text = repr(block)
        assert type(block).__name__ in text, (kind, name, text)
        for f in dataclasses.fields(params_cls):
            value = getattr(block.params, f.name)
            assert f"{f.name}={value!r}" in text, (kind, name, f.name, text)


def test_every_numeric_parameter_declares_a_range():
    """Only signed quantities (positions, directions, torques) may take any finite value."""
    classes = [c.Params for reg in (OBSERVERS, CONTROLLERS, ENVIRONMENTS, REFERENCES)
               for c in reg.values()] + [c.Params for c in ADMITTANCE_MODELS.values()]
    for params_cls in classes:
        for f in dataclasses.fields(params_cls):
            numeric = isinstance(f.default, (int, float, tuple)) and not isinstance(f.default,
                                                                                    bool)
            if numeric and f.metadata["check"] == "any":
                assert f.name in SIGNED, (params_cls.owner, f.name)


def test_bad_parameter_values_raise_parameter_error(twolink, tmp_path):
    """Every declared range is enforced, and the error names the parameter and its owner."""
    checked = 0
    for kind, name, params_cls, make in _blocks(twolink, tmp_path):
        for f in dataclasses.fields(params_cls):
            for bad in _bad_values(f):
                with pytest.raises(ParameterError) as info:
                    make({f.name: bad})
                exc = info.value
                assert exc.name in (f.name, f"{f.name}[0]"), (kind, name, f.name, exc.name)
                assert f.name in str(exc) and params_cls.owner in str(exc)
                checked += 1
    assert checked > 100


@pytest.mark.parametrize("make,field,bad", [
    # the brief's list: rho outside (0, 1), T <= 0, phi <= 0, negative gains
    (lambda m, p: OBSERVERS["arbitrary_time"](m, H, p), "rho_o1", 1.0),
    (lambda m, p: OBSERVERS["arbitrary_time"](m, H, p), "rho_o2", 0.0),
    (lambda m, p: OBSERVERS["arbitrary_time"](m, H, p), "T_o1", 0.0),
    (lambda m, p: OBSERVERS["arbitrary_time"](m, H, p), "T_o2", -1.0),
    (lambda m, p: OBSERVERS["arbitrary_time"](m, H, p), "gamma_o", -470.0),
    (lambda m, p: OBSERVERS["arbitrary_time"](m, H, p), "iota_o", 0.0),
    (lambda m, p: OBSERVERS["momentum"](m, H, p), "gain", -50.0),
    (lambda m, p: CONTROLLERS["arbitrary_time"](m, H, p), "rho_ec1", 1.2),
    (lambda m, p: CONTROLLERS["arbitrary_time"](m, H, p), "rho_ec2", -0.3),
    (lambda m, p: CONTROLLERS["arbitrary_time"](m, H, p), "T_ec1", 0.0),
    (lambda m, p: CONTROLLERS["arbitrary_time"](m, H, p), "band", 0.0),
    (lambda m, p: CONTROLLERS["arbitrary_time"](m, H, p), "band", -1e-3),
    (lambda m, p: CONTROLLERS["predefined_time"](m, H, p), "T_c", 0.0),
    (lambda m, p: CONTROLLERS["predefined_time"](m, H, p), "eta", 1.0),
    (lambda m, p: CONTROLLERS["predefined_time"](m, H, p), "lam", -5.0),
    (lambda m, p: CONTROLLERS["computed_torque"](m, H, p), "kp", -1.0),
    (lambda m, p: CONTROLLERS["computed_torque"](m, H, p), "kv", -1.0),
    (lambda m, p: ENVIRONMENTS["joint_spring"](m, p), "ke", [-10.0]),
    (lambda m, p: ENVIRONMENTS["contact"](m, p), "stiffness", -1.0),
    (lambda m, p: ENVIRONMENTS["contact"](m, p), "dissipation", -1.0),
    (lambda m, p: ENVIRONMENTS["contact"](m, p), "exponent", 0.0),
    (lambda m, p: ENVIRONMENTS["contact"](m, p), "law", "hertz"),
    (lambda m, p: AdmittanceModel(m, H, p), "Md", [0.0]),
    (lambda m, p: AdmittanceModel(m, H, p), "Kd", [-100.0]),
])
def test_named_bad_values(twolink, make, field, bad):
    with pytest.raises(ParameterError) as info:
        make(twolink, {field: bad})
    assert info.value.name.split("[")[0] == field


def test_per_joint_lengths_and_control_period(twolink):
    """Per-joint tuples need 1 or nv values; the control period must be finite and > 0."""
    with pytest.raises(ParameterError, match="ke"):
        ENVIRONMENTS["joint_spring"](twolink, {"ke": [1.0, 2.0, 3.0]})
    with pytest.raises(ParameterError, match="Cd"):
        AdmittanceModel(twolink, H, {"Cd": [1.0, 2.0, 3.0]})
    with pytest.raises(ParameterError, match="amplitude"):
        REFERENCES["sinusoid"](twolink, {"amplitude": [0.1, 0.2, 0.3]})
    for cls in (*OBSERVERS.values(), *CONTROLLERS.values()):
        for h in (0.0, -1e-4, math.inf, math.nan):
            with pytest.raises(ParameterError) as info:
                cls(twolink, h)
            assert info.value.name == "control_period"


@pytest.mark.parametrize("robot", ["twolink"])
def test_unknown_keys_list_valid_keys(request, tmp_path, robot):
    model = request.getfixturevalue(robot)
    for kind, name, params_cls, make in _blocks(model, tmp_path):
        with pytest.raises(ConfigError) as info:
            make({"not_a_parameter": 1.0})
        assert not isinstance(info.value, ParameterError)
        text = str(info.value)
        assert "not_a_parameter" in text
        for f in dataclasses.fields(params_cls):
            assert f.name in text, (kind, name, f.name, text)


def test_config_level_errors(twolink):
    """The same checks through SimulationConfig: bad values and unknown keys anywhere."""
    with pytest.raises(ParameterError) as info:
        simulate(robot="twolink", duration=0.01, observer_params={"T_o1": 0.0}, model=twolink)
    assert info.value.name == "T_o1"
    with pytest.raises(ConfigError, match="T_ec1"):
        simulate(robot="twolink", duration=0.01, controller_params={"T_ec": 1.0}, model=twolink)
    with pytest.raises(ConfigError) as info:
        SimulationConfig.from_mapping({"durration": 1.0})
    for key in SimulationConfig.field_names():
        assert key in str(info.value)
    for name in ("observer", "controller", "environment", "reference"):
        with pytest.raises(ConfigError, match="choose from"):
            simulate(robot="twolink", duration=0.01, model=twolink, **{name: "bogus"})
