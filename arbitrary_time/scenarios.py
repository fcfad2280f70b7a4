r"""Named contact tasks in task space, built for any registered arm (``atc-sim run --scenario``).

``press_slide_release``: the tool starts at rest 2 cm above a horizontal surface (10 kN/m,
100 N s/m: a stiff rubber pad or a compliant fixture), approaches it at about 2 cm/s, presses
with a target force, slides 8 cm along it, holds, and lifts off. Force regulation is by the
task-space admittance alone: the reference is placed :math:`d = F^*(1/K_d + 1/k_e)` below the
surface, so at rest :math:`K_d (x_r - x_d) = \hat F = k_e\,\delta = F^*` with a
penetration :math:`\delta = F^*/k_e` = 1 mm (the reference asks for 4.3 mm). The surface is
Kelvin–Voigt (the force steps by :math:`c\,\dot d` at the touch); with the plane's
``law = "hunt_crossley"`` (:math:`\alpha = c/F^*`, the same damping at 1 mm) the force is
continuous there, but the force estimate recovers no faster (README, *Interaction in task
space*; ``examples/contact_laws.py``), so the scenario keeps the simpler law.

Its observer is the paper's, designed for the task (``CONTACT_OBSERVER``) by a rule stated
from the task's requirement: the force estimate must be back in its band within
``FORCE_RECOVERY_REQUIREMENT`` = 20 ms of each touch or lift-off (a task requirement, judged as
one). After a switch the estimate needs the adaptive gain's growth time T_α and then T_o2
(paper-notes §19); the rule gives T_o2 (and T_o1) a quarter of the requirement and leaves three
quarters to the gain's growth (measured at the touch: 5-10 ms; with T_o = 10 ms the recovery
took 19-20 ms, no margin). The sign term of Eq. (8) takes the implicit-Euler step, whose
absence leaves a chatter of αo h per joint (paper-notes §13). Theorem 1's own window after a
switch, T_α + T_o2 with T_α ≤ π/(2√γ_o) = 72 ms at the default γ_o, is wider than the
requirement: the theorem does not promise the 20 ms, the measurement shows it.
``paper_observer=True`` keeps the paper's values (T_o = 1 s, explicit step); ``atc-sim
paper`` runs both.

``push``: the tool holds a set-point; a person pushes it with 10 N horizontally (raised-cosine
ramps of 0.3 s, held 1.5 s); the arm yields :math:`F/K_d` = 2 cm and returns.

Both start at rest at the robot's home posture (no initial offset: the arm is where it is).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from .block import lookup
from .config import SimulationConfig
from .model import RobotModel, load_robot

SURFACE_STIFFNESS = 10_000.0  # [N/m]
SURFACE_DAMPING = 100.0  # [N s/m]
CLEARANCE = 0.02  # [m] start height above the surface
TARGET_FORCE = 10.0  # [N]
SLIDE = (0.08, 0.0, 0.0)  # [m]
PRESS_ADMITTANCE = {"Md": [3.0], "Dd": [300.0], "Kd": [3000.0]}  # [kg, N s/m, N/m]
PUSH_FORCE = (0.0, 10.0, 0.0)  # [N]
PUSH_ADMITTANCE = {"Md": [2.0], "Dd": [60.0], "Kd": [500.0]}
#: [s] task requirement of press_slide_release: the force estimate back in its band this soon
#: after each contact switch
FORCE_RECOVERY_REQUIREMENT = 0.02
#: the observer of press_slide_release: the paper's, with T_o1 = T_o2 a quarter of the
#: recovery requirement (the rest is left to the adaptive gain's growth, paper-notes §19)
CONTACT_OBSERVER = {"T_o1": FORCE_RECOVERY_REQUIREMENT / 4,
                    "T_o2": FORCE_RECOVERY_REQUIREMENT / 4,  # [s]
                    "implicit_injection": True}
FORCE_TOLERANCE = 0.05  # relative: |f_n - F*| <= 5 % F* while pressing (after settling)
SETTLE = 0.5  # [s] after the approach ends, before the force is judged


@dataclasses.dataclass(frozen=True)
class Phases:
    """Times [s] at which each phase of press_slide_release ends."""

    rest: float
    approach: float
    press: float
    slide: float
    hold: float
    release: float
    end: float

    def scaled(self, pace: float) -> "Phases":
        return Phases(*(pace * v for v in dataclasses.astuple(self)))

    def judged_window(self) -> tuple[float, float]:
        """Where the contact force is held to its target: pressing, sliding, holding."""
        return self.approach + SETTLE, self.hold


PRESS_PHASES = Phases(rest=1.0, approach=3.0, press=4.0, slide=6.0, hold=7.0, release=8.0,
                      end=9.0)


def _tool_position(model: RobotModel) -> np.ndarray:
    import pinocchio as pin

    data = model.model.createData()
    fid = model.frame_id(model.default_ee_frame())
    pin.framesForwardKinematics(model.model, data, model.home())
    return data.oMf[fid].translation.copy()


def press_depth(target: float = TARGET_FORCE, kd: float = PRESS_ADMITTANCE["Kd"][0],
                ke: float = SURFACE_STIFFNESS) -> float:
    """How far below the surface x_d is placed for a contact force ``target`` [m]."""
    return target * (1.0 / kd + 1.0 / ke)


def press_slide_release(robot: str, pace: float = 1.0,
                        paper_observer: bool = False) -> SimulationConfig:
    """The press-slide-release task on ``robot``; ``pace`` < 1 compresses the timeline;
    ``paper_observer``: the paper's observer values instead of ``CONTACT_OBSERVER``.
    """
    model = load_robot(robot)
    ph = PRESS_PHASES.scaled(pace)
    x0 = _tool_position(model)
    down = -(CLEARANCE + press_depth())
    slide = np.array(SLIDE)
    points = [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, down), (0.0, 0.0, down),
              (slide[0], slide[1], down), (slide[0], slide[1], down),
              (slide[0], slide[1], 0.0)]
    times = [0.0, ph.rest, ph.approach, ph.press, ph.slide, ph.hold, ph.release]
    plane = (x0 - np.array([0.0, 0.0, CLEARANCE])).tolist()
    return SimulationConfig(
        robot=robot, duration=ph.end, initial_offset=0.0, reference="waypoints",
        reference_params={"points": [c for p in points for c in p], "times": times},
        admittance_model="task", admittance_params=dict(PRESS_ADMITTANCE),
        observer_params={} if paper_observer else dict(CONTACT_OBSERVER),
        environment="contact",
        environment_params={"kind": "plane", "point": plane, "normal": [0.0, 0.0, 1.0],
                            "stiffness": SURFACE_STIFFNESS, "damping": SURFACE_DAMPING})


def push(robot: str, pace: float = 1.0) -> SimulationConfig:
    """The push task on ``robot``: a set-point, a 10 N push at the tool, release."""
    return SimulationConfig(
        robot=robot, duration=4.0 * pace, initial_offset=0.0, reference="cartesian_setpoint",
        admittance_model="task", admittance_params=dict(PUSH_ADMITTANCE),
        environment="contact",
        environment_params={"kind": "force", "force": list(PUSH_FORCE), "t0": 0.5 * pace,
                            "rise": 0.3 * pace, "hold": 1.5 * pace})


SCENARIOS: dict[str, Callable[..., SimulationConfig]] = {
    "press_slide_release": press_slide_release, "push": push}
DESCRIPTIONS = {
    "press_slide_release": "approach a 10 kN/m surface at ~2 cm/s, press 10 N, slide 8 cm, lift "
                           f"(observer: T_o1 = T_o2 = {1e3 * CONTACT_OBSERVER['T_o2']:g} ms, "
                           "implicit step of Eq. 8)",
    "push": "hold a set-point; a 10 N push at the tool for 1.5 s; yield 2 cm and return",
}


def scenario_config(name: str, robot: str, pace: float = 1.0, **options) -> SimulationConfig:
    """The configuration of a named scenario on a registered robot (``options``: the
    scenario function's own keywords).
    """
    return lookup(SCENARIOS, name, "scenario")(robot, pace, **options)
