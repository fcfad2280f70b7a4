# /// script
# dependencies = ["arbitrary-time"]
# ///
"""press_slide_release with the plane's two contact laws and the observer's settling times.

Kelvin–Voigt (the scenario's surface, k d + c ḋ) steps the force by c ḋ at the touch;
Hunt–Crossley, k d (1 + α ḋ) with α = c / F* (the same damping at the pressing depth F*/k),
starts from zero. For each law and robot this prints the force-estimate recovery after the
touch and the lift-off (the report's ``force_error_recovery_s``), the force step over the two
samples around the touch, the peak force error in the 0.5 s before lift-off, the s_ec
excursion after the touch, the force error and αo 4 ms after the touch with the contact
torque's rate over the ms before, the contact force's deviation from its target while
judged, the peak αo and the verdicts of the force and s_ec claims. ``--approach-extra S``
lengthens the approach by S seconds (a slower touch; the later phases shift by S).

The observer is the scenario's (designed for its switch windows: T_o1 = T_o2 = 5 ms and the
implicit step of Eq. (8)); ``--paper-observer`` starts from the paper's values instead
(T_o = 1 s, explicit step). ``--observer-times T ...`` runs the task once per T with the
designed settling times T_o1 = T_o2 = T (the method's own knob) and adds T and whether the
first recovery is within it, so that the arbitrary-time promise is measured at a contact
switch. ``--extensions NAME ...`` switches on observer extensions beyond the paper, e.g. the
implicit-Euler steps ``implicit_injection`` (paper-notes §13) and ``implicit_gain_update``
(§8). ``--noise-dq SIGMA`` adds seeded Gaussian noise of SIGMA rad/s to the measured joint
velocities, ``--rate-source NAME`` picks the observer's ṗ source. Each run simulates 9 s
(plus S) at h = 1e-4 s, 20-40 s each.

    python examples/contact_laws.py [--robots panda ur5] [--laws kelvin_voigt hunt_crossley]
                                    [--approach-extra 3] [--paper-observer]
                                    [--observer-times 1 0.1 0.01]
                                    [--extensions implicit_injection] [--noise-dq 1e-5]
                                    [--rate-source levant]
"""


from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from arbitrary_time import metrics
from arbitrary_time.observers import RATE_SOURCES
from arbitrary_time.paper import claims
from arbitrary_time.paper.contact import (
    force_error_through_inertia,
    normal_forces,
    recovery_times,
)
from arbitrary_time.scenarios import (
    PRESS_PHASES,
    SURFACE_DAMPING,
    TARGET_FORCE,
    scenario_config,
)
from arbitrary_time.simulation import simulate

LAWS = {"kelvin_voigt": {"law": "kelvin_voigt"},
        "hunt_crossley": {"law": "hunt_crossley", "dissipation": SURFACE_DAMPING / TARGET_FORCE,
                          "exponent": 1.0}}
BEFORE_LIFT = 0.5  # [s] window before lift-off in which the force error's peak is reported


EXTENSIONS = ("implicit_injection", "implicit_gain_update", "freeze_on_saturation")


@dataclasses.dataclass(frozen=True)
class Variant:
    """What one run changes in press_slide_release."""

    law: str = "kelvin_voigt"
    extra: float = 0.0  # [s] longer approach
    observer_time: float | None = None  # [s] T_o1 = T_o2 (None: the base observer's)
    extensions: tuple[str, ...] = ()  # boolean observer options switched on
    paper_observer: bool = False  # start from the paper's observer values
    noise_dq: float = 0.0  # [rad/s] velocity noise
    rate_source: str | None = None  # the observer's p-dot source (None: the base observer's)


def config(robot: str, v: Variant):
    """press_slide_release on ``robot`` changed as ``v`` says."""
    base = scenario_config("press_slide_release", robot, paper_observer=v.paper_observer)
    times = [t if i < 2 else t + v.extra for i, t in enumerate(base.reference_params["times"])]
    observer = dict(base.observer_params)
    if v.observer_time is not None:
        observer.update(T_o1=v.observer_time, T_o2=v.observer_time)
    observer.update(dict.fromkeys(v.extensions, True))
    if v.rate_source is not None:
        observer["rate_source"] = v.rate_source
    return dataclasses.replace(
        base, duration=base.duration + v.extra, observer_params=observer,
        sensor={**base.sensor, "noise_dq": v.noise_dq} if v.noise_dq else base.sensor,
        environment_params={**base.environment_params, **LAWS[v.law]},
        reference_params={**base.reference_params, "times": times})


def after_touch(result, touch: float, at: float = 4e-3) -> dict:
    """Force error and αo ``at`` s after the touch, and the mean ‖τ̇_ext‖ from 1 ms to then
    (the rate the estimate has to follow while αo is still growing).
    """
    t = result["t"]
    k = int(np.searchsorted(t, touch + at))
    rate = np.linalg.norm(np.gradient(result["tau_ext"], t, axis=0), axis=1)
    ramp = (t >= touch + 1e-3) & (t <= touch + at)
    ms = f"{1e3 * at:g} ms after the touch"
    return {f"force error {ms}": f"{metrics.error_norm(result, 'force_error')[k]:.2g} N m",
            f"alpha_o {ms}": f"{result['alpha_o'][k].max():.3g}",
            f"mean |d tau_ext/dt| 1-{1e3 * at:g} ms": f"{rate[ramp].mean():.3g} N m/s"}


def measure(robot: str, v: Variant) -> dict:
    """The contact metrics of one run."""
    result = simulate(config(robot, v))
    extra = v.extra
    t, f = result["t"], normal_forces(result)[0]
    a, b = PRESS_PHASES.judged_window()
    judged = (t >= a + extra) & (t <= b + extra)
    switches = metrics.switch_times(result)
    touch = int(np.searchsorted(t, switches[0]))
    speed = -np.gradient(result["x_tool"][:, 2], t)[touch]
    before = (t >= switches[-1] - BEFORE_LIFT) & (t < switches[-1])
    verdicts = {q: claims.settling_claim(q, "", "", robot, result, q)["pass"]
                for q in ("force_error", "s_ec")}
    bound = metrics.bound_for(result, "force_error")[0]
    first = recovery_times(result)[0]
    observer = result.metadata["observer"]["params"]
    judged_error = metrics.error_norm(result, "force_error")[
        (t >= bound) & ~metrics.switch_mask(result)]
    return {"robot": robot, "law": v.law, "T_o": f"{bound:g} s",
            "implicit step of Eq. (8)": observer["implicit_injection"],
            "extensions": ", ".join(v.extensions) or "none", "noise_dq": v.noise_dq,
            "rate source": observer["rate_source"],
            "first recovery within T_o": first is not None and bound is not None
            and first <= bound,
            "touch speed": f"{1e3 * speed:.1f} mm/s",
            "force step": f"{f[touch + 1] - f[touch - 1]:.3g} N",
            "recovery": ", ".join("> 0.4 s" if x is None else f"{1e3 * x:.0f} ms"
                                  for x in recovery_times(result)),
            "pre-lift peak": f"{metrics.error_norm(result, 'force_error')[before].max():.3g} N m",
            "s_ec at touch": f"{force_error_through_inertia(result, robot)[0]:.3g} rad/s",
            **after_touch(result, switches[0]),
            "|f - F*|": f"{np.abs(f[judged] - TARGET_FORCE).max():.2g} N",
            "median force error outside windows": f"{np.median(judged_error):.3g} N m",
            "peak alpha_o": f"{result['alpha_o'].max():.3g}",
            "force claim": verdicts["force_error"], "s_ec claim": verdicts["s_ec"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["panda", "ur5"])
    parser.add_argument("--laws", nargs="+", choices=list(LAWS), default=list(LAWS))
    parser.add_argument("--approach-extra", type=float, default=0.0, metavar="S")
    parser.add_argument("--observer-times", type=float, nargs="+", default=[None],
                        metavar="T", help="T_o1 = T_o2 [s] of each run (default: the paper's)")
    parser.add_argument("--extensions", nargs="+", choices=EXTENSIONS, default=[],
                        metavar="NAME", help="observer extensions to switch on")
    parser.add_argument("--paper-observer", action="store_true",
                        help="start from the paper's observer values, not the scenario's")
    parser.add_argument("--noise-dq", type=float, default=0.0, metavar="SIGMA",
                        help="velocity noise [rad/s]")
    parser.add_argument("--rate-source", choices=list(RATE_SOURCES), metavar="NAME",
                        help="the observer's p-dot source (default: the scenario's)")
    args = parser.parse_args()
    for robot in args.robots:
        for law in args.laws:
            for observer_time in args.observer_times:
                row = measure(robot, Variant(law, args.approach_extra, observer_time,
                                             tuple(args.extensions), args.paper_observer,
                                             args.noise_dq, args.rate_source))
                print("; ".join(f"{k}: {v}" for k, v in row.items()), flush=True)


if __name__ == "__main__":
    main()
