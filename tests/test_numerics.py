"""Default runs on every registered robot raise no floating-point warning and stay finite."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import arbitrary_time as at
from arbitrary_time.robots import ROBOTS

pytestmark = pytest.mark.filterwarnings("error")


@pytest.mark.parametrize("robot", sorted(ROBOTS))
@pytest.mark.parametrize("environment", ["joint_spring", "contact"])
def test_default_run_is_warning_free(robot, environment):
    """Overflow, invalid-value and divide-by-zero become exceptions here (np.errstate)."""
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        result = at.simulate(at.SimulationConfig(robot=robot, environment=environment,
                                                 duration=0.1))
    for key in result.keys():
        assert np.all(np.isfinite(result[key])), key
