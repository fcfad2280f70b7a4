# /// script
# dependencies = ["arbitrary-time"]
# ///
"""Run the force observer offline on recorded data: a saved run, or a robot's own log.

A run recorded at every control step (``record_every = 1``) holds everything the observer
read online: q, q̇ and the torque applied in each period. Replaying them through a fresh
observer gives the recorded estimate again, bit for bit; a different observer (here the
classical momentum observer) can be compared on the same data. A log sampled more coarsely
than the observer's period is refused with a clear error rather than giving wrong numbers.

    python examples/offline_observer.py [OUTPUT_DIR]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

import arbitrary_time as at
from arbitrary_time.observers import make_observer
from arbitrary_time.offline import observe, observe_recording


def main(out: Path) -> None:
    model = at.load_robot("twolink")
    config = at.SimulationConfig(robot="twolink", duration=2.0, record_every=1,
                                 environment="joint_spring")
    at.simulate(config, model=model).save(out)  # a run, recorded at every 1e-4 s step

    run = at.SimulationResult.load(out)  # ... later, or elsewhere: read it back
    offline = observe_recording(run, model)  # the run's own observer, offline
    same = np.array_equal(offline, run.tau_ext_hat)
    print(f"offline arbitrary-time observer equals the online estimate bit for bit: {same}")

    classical = make_observer("momentum", model, run.metadata["control_period"], {"gain": 50})
    other = observe(classical, run.t, run.q, run.dq, run.tau)
    for name, estimate in (("arbitrary_time", offline), ("momentum (gain 50)", other)):
        error = np.linalg.norm(estimate - run.tau_ext, axis=1)
        print(f"{name:20s} max |tau_hat - tau_ext| after 1 s: {error[run.t >= 1].max():.2e} N m")

    coarse = at.simulate(config.replace(record_every=10), model=model)  # one sample per ms
    try:
        observe_recording(coarse, model)
    except at.ConfigError as exc:
        print(f"refused, as it should be: {exc.what}")


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            main(Path(tmp))
