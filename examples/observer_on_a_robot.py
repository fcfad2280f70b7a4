# /// script
# dependencies = ["arbitrary-time"]
# ///
"""Run the paper's force observer outside the simulator, as on a real robot.

A robot driver gives q, q̇ each control period and takes a torque; the observer only needs
those and the URDF. Here a Pinocchio plant stands in for the hardware, with a 2 N m push on
joint 2 from t = 0.5 s; the loop itself is what you would run on the real arm.
"""

from __future__ import annotations

import numpy as np

import arbitrary_time as at
from arbitrary_time.environments import make_environment
from arbitrary_time.integrators import Plant
from arbitrary_time.observers import make_observer

H = 1e-3  # control period [s] of a typical 1 kHz robot interface


class FakeRobot:
    """Stand-in for a robot driver: read_state() -> (q, dq); send_torque(tau)."""

    def __init__(self, model: at.RobotModel) -> None:
        push = make_environment("torque", model, {"profile": "step", "torque": [0.0, 2.0],
                                                  "t0": 0.5})
        self.plant = Plant(model, push, "rk4", H / 10)
        self.q = np.array([0.3, -0.2])
        self.dq = np.zeros(model.nv)
        self.t = 0.0
        self.model = model

    def read_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q.copy(), self.dq.copy()

    def send_torque(self, tau: np.ndarray) -> None:
        self.plant.step(self.t, self.q, self.dq, tau, 10)
        self.t += H


def main() -> None:
    model = at.load_robot("twolink")
    robot = FakeRobot(model)
    observer = make_observer("arbitrary_time", model, H)
    q, dq = robot.read_state()
    observer.reset(q, dq)
    tau = np.zeros(model.nv)
    for k in range(2000):
        q, dq = robot.read_state()
        if k:
            tau_ext_hat = observer.update(q, dq, tau)  # tau: what was applied last period
        else:
            tau_ext_hat = observer.tau_ext_hat
        terms = model.terms(q, dq)
        tau = terms.G + terms.C @ dq - terms.M @ (20.0 * dq)  # gravity comp. + damping
        robot.send_torque(tau)
        if k % 250 == 0:
            print(f"t = {k * H:5.2f} s   tau_ext_hat = {np.round(tau_ext_hat, 3)} N m")


if __name__ == "__main__":
    main()
