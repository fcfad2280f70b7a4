"""Every compiled kernel against its block's plain-numpy twin (``reference_step``), at 1e-12.

Cases come from the registries (every block, every parameter choice and switch; see
``arbitrary_time.testing.block_cases``), so a newly registered block is held to its twin with
no edit here. Each step starts the twin from the compiled block's state, so the comparison is
of one step of the map, not of two trajectories that a sliding mode could drive apart.
Tolerance: 1e-12 relative to the largest value in the block's buffer (the two differ only in
summation order, a few ulp).

The layout tuples are checked against the index constants of each block's module as well: a
swapped constant would make a kernel read the wrong signal silently.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

from arbitrary_time.controllers import CONTROLLERS, AdmittanceModel
from arbitrary_time.controllers.base import Controller
from arbitrary_time.environments import ENVIRONMENTS
from arbitrary_time.layout import check_constants
from arbitrary_time.observers import OBSERVERS, RATE_SOURCES
from arbitrary_time.testing import block_cases, case_id

H = 1e-4  # [s]
STEPS = 200
ROBOTS = ["twolink", "twolink_continuous"]
REL = 1e-12


def trajectory(model, k):
    """A smooth measured state at step k, its M, C, G, and an applied and external torque."""
    t = k * H
    phase = np.arange(model.nv) + 1.0
    delta = 0.4 * np.sin(3.0 * t * phase + phase)
    q = model.integrate(model.neutral(), delta)
    dq = 1.2 * np.cos(3.0 * t * phase + phase) * phase
    terms = model.terms(q, dq)
    tau = 5.0 * np.sin(7.0 * t + phase)
    tau_ext = 2.0 * np.cos(5.0 * t * phase)
    return q, dq, terms, tau, tau_ext


def assert_twin(block, twin, k):
    scale = max(1.0, float(np.max(np.abs(block.signals.data))))
    np.testing.assert_allclose(twin.signals.data, block.signals.data, rtol=0.0,
                               atol=REL * scale, err_msg=f"step {k}")


def sync(block, twin):
    twin.signals.data[:] = block.signals.data
    if hasattr(block, "source"):
        twin.source.state[:] = block.source.state


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("case", block_cases(OBSERVERS), ids=case_id)
def test_observer_kernel_matches_its_twin(case, robot, request):
    model = request.getfixturevalue(robot)
    name, params = case
    block, twin = (OBSERVERS[name](model, H, params) for _ in range(2))
    q, dq, terms, _, _ = trajectory(model, 0)
    block.reset(q, dq, terms)
    for k in range(1, STEPS):
        q, dq, terms, tau, tau_ext = trajectory(model, k)
        sync(block, twin)
        block.step(q, dq, tau, terms.M, terms.C, terms.G, tau_ext)
        twin.reference_step(q, dq, tau, terms.M, terms.C, terms.G, tau_ext)
        assert_twin(block, twin, k)
        if hasattr(block, "source"):
            np.testing.assert_allclose(twin.source.state, block.source.state, rtol=0.0,
                                       atol=REL * max(1.0, np.max(np.abs(block.source.state))))


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("case", block_cases(CONTROLLERS), ids=case_id)
def test_controller_kernel_matches_its_twin(case, robot, request):
    """The tracking error shrinks from 0.3 rad to 1e-5 rad over the run, so Φe1's polynomial
    band (|e1| ≤ 1e-3) and its main branch are both exercised.
    """
    model = request.getfixturevalue(robot)
    name, params = case
    block, twin = (CONTROLLERS[name](model, H, params) for _ in range(2))
    for k in range(STEPS):
        q, dq, terms, _, tau_ext_hat = trajectory(model, k)
        size = 0.3 * (1e-5 / 0.3) ** (k / (STEPS - 1))
        q_r = model.integrate(q, -size * np.cos(np.arange(model.nv) + k))
        dq_r, ddq_r = dq + 0.5 * size, -2.0 * dq
        sync(block, twin)
        block.step(q, dq, q_r, dq_r, ddq_r, tau_ext_hat, terms.M, terms.C, terms.G)
        twin.reference_step(q, dq, q_r, dq_r, ddq_r, tau_ext_hat, terms.M, terms.C, terms.G)
        assert_twin(block, twin, k)


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("enabled", [True, False])
def test_admittance_kernel_matches_its_twin(enabled, robot, request):
    model = request.getfixturevalue(robot)
    block, twin = (AdmittanceModel(model, H, enabled=enabled) for _ in range(2))
    for k in range(STEPS):
        q_d, dq_d, _, _, tau_ext_hat = trajectory(model, k)
        ddq_d = -dq_d
        sync(block, twin)
        block.step(q_d, dq_d, ddq_d, tau_ext_hat)
        twin.reference_step(q_d, dq_d, ddq_d, tau_ext_hat)
        assert_twin(block, twin, k)


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("case", block_cases(ENVIRONMENTS), ids=case_id)
def test_environment_torque_matches_its_twin(case, robot, request):
    """Compiled environments (the plant's RK4 evaluates them inside its stages) against their
    numpy form; the others' torque is numpy already. Times cross a step or impulse edge.
    """
    model = request.getfixturevalue(robot)
    name, params = case
    env = ENVIRONMENTS[name](model, {**ENVIRONMENTS[name].contract_params, **params})
    out = np.zeros(model.nv)
    for k in range(STEPS):
        q, dq, _, _, _ = trajectory(model, 40 * k)
        t = 0.02 * k / STEPS
        env.torque(t, q, dq, out)
        np.testing.assert_allclose(env.reference_torque(t, q, dq), out, rtol=REL,
                                   atol=REL * max(1.0, float(np.max(np.abs(out)))))


LAYOUT_BLOCKS = [*OBSERVERS.values(), *CONTROLLERS.values(), AdmittanceModel]


@pytest.mark.parametrize("cls", LAYOUT_BLOCKS, ids=lambda c: c.__name__)
def test_layout_constants_match_the_declared_names(cls):
    namespace = vars(sys.modules[cls.__module__])
    problems = check_constants(getattr(cls, "LAYOUT", ()), namespace)
    problems += check_constants(getattr(cls, "CONSTANTS", ()), namespace)
    assert not problems, problems
    layout_keys = {n.upper() for n in getattr(cls, "LAYOUT", ())}
    constant_keys = {n.upper() for n in getattr(cls, "CONSTANTS", ())}
    assert not layout_keys & constant_keys, "a name is both a buffer row and a constant"


@pytest.mark.parametrize("cls", list(RATE_SOURCES.values()), ids=lambda c: c.name)
def test_rate_source_state_constants_match_the_declared_names(cls):
    assert not check_constants(cls.STATE, vars(sys.modules[cls.__module__]))


def test_a_law_without_its_kernel_fails_at_construction(twolink):
    class Forgetful(Controller):
        name = "forgetful"

        def reference_step(self, *args) -> None:
            pass

    with pytest.raises(TypeError, match="kernel"):
        Forgetful(twolink, H)
