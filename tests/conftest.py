"""Shared fixtures: robots loaded once per session and a seeded random generator."""

from __future__ import annotations

import signal

import numpy as np
import pytest

import arbitrary_time as at

# A suite started in the background by a non-interactive shell (``cmd &``) inherits SIGINT
# ignored, and every process it starts would inherit that too; the tests that press Ctrl-C on
# a child need the default, so the suite takes Python's own handler back.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(scope="session")
def twolink() -> at.RobotModel:
    """The paper's 2-link arm, parameter Set A."""
    return at.load_robot("twolink")


@pytest.fixture(scope="session")
def panda() -> at.RobotModel:
    """Franka Panda with its fingers locked (7 joints)."""
    return at.load_robot("panda")


@pytest.fixture(scope="session")
def twolink_continuous() -> at.RobotModel:
    """Set A arm whose first joint is continuous (nq = 3, nv = 2)."""
    return at.load_robot("twolink_continuous")


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator: tests are deterministic."""
    return np.random.default_rng(42)
