"""Blocks offline: an observer replayed on a saved run equals the online estimate bit for bit,
and input sampled at another period than the observer's is refused.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from arbitrary_time import SimulationResult, simulate
from arbitrary_time.exceptions import ConfigError
from arbitrary_time.observers import make_observer
from arbitrary_time.offline import observe, observe_recording


@pytest.mark.parametrize("observer, params", [
    ("arbitrary_time", {}), ("momentum", {}), ("arbitrary_time", {"rate_source": "oracle"}),
    ("arbitrary_time", {"rate_source": "sliding_mode", "per_joint_gain": True})])
def test_offline_equals_online_bit_for_bit(twolink, tmp_path, observer, params):
    online = simulate(robot="twolink", duration=0.3, record_every=1, observer=observer,
                      observer_params=params, model=twolink)
    online.save(tmp_path)
    saved = SimulationResult.load(tmp_path)
    offline = observe_recording(saved, twolink)
    assert np.array_equal(offline, saved.tau_ext_hat)
    assert np.abs(offline).max() > 0  # not trivially zero


def test_coarser_recording_is_refused(twolink):
    run = simulate(robot="twolink", duration=0.05, model=twolink)  # one sample per 1 ms
    with pytest.raises(ConfigError, match="0.001 s apart but the observer's period is 0.0001"):
        observe_recording(run, twolink)


def test_irregular_sample_times_are_refused(twolink):
    observer = make_observer("momentum", twolink, 1e-3)
    t = np.array([0.0, 1e-3, 2e-3, 3.5e-3])
    q = np.zeros((4, 2))
    with pytest.raises(ConfigError, match="samples 2 and 3"):
        observe(observer, t, q, q, q)
    with pytest.raises(ConfigError, match="tau has shape"):
        observe(observer, t[:3], q[:3], q[:3], q[:2])


def test_offline_example_runs():
    example = Path(__file__).parent.parent / "examples" / "offline_observer.py"
    out = subprocess.run([sys.executable, str(example)], capture_output=True, text=True,
                         timeout=300, check=True).stdout
    assert "bit for bit: True" in out and "refused" in out
