"""Drive presets: the sensing, timing and discrete-time options of a real arm (extension).

``[sensor] preset = "NAME"`` (``--sensor-param preset=NAME``) fills in the keys below; a key
given explicitly in ``[sensor]``, ``observer_params`` or ``controller_params`` wins, and the
control period and plant step are the preset's only while the configuration leaves them at
their defaults (1e-4 s, none). ``ideal`` changes nothing (the paper's world). Every number is
listed with where it comes from in :data:`SOURCES` (``atc-sim list --params`` prints both);
"assumed" marks the ones no public datasheet gives.

The preset is expanded into the configuration's own fields when the configuration is built
(its ``config.toml`` and ``metadata.json`` then hold every value, and a replay expands to the
same). So a preset is chosen on a configuration that has none: ``replace`` of the preset name
on an already expanded configuration keeps the values the first preset set.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

DEFAULT_CONTROL_PERIOD = 1e-4  # SimulationConfig's default (the paper's h)


@dataclass(frozen=True)
class DrivePreset:
    """One preset: what it sets and the source of each number."""

    description: str
    control_period: float | None = None
    plant_step: float | None = None
    sensor: Mapping[str, Any] = field(default_factory=dict)
    observer_params: Mapping[str, Any] = field(default_factory=dict)
    controller_params: Mapping[str, Any] = field(default_factory=dict)
    sources: Mapping[str, str] = field(default_factory=dict)


_ENCODER = "assumed: 20-bit absolute joint encoders (2^20 counts/rev), typical of cobot joints"
_VELOCITY = ("assumed: the velocity is the encoder difference over the control period (the "
             "mean of the drive's own faster differences); measured best of the chains in "
             "docs/results/real_arm.md (a 100 Hz low-pass at 10 kHz lags 1.6 ms and doubles the "
             "force error)")
_TORQUE = ("assumed: 16-bit torque command over +-87 N m (87 N m: Franka's joint 1-4 torque "
           "limit, Franka Research 3 datasheet) = 2.7e-3 N m per step")
_OBSERVER = ("measured in docs/results/real_arm.md: the Levant filtering differentiator for "
             "p-dot (the default backward difference is refused), implicit steps of Eqs. (8) "
             "and (10) (the s_ec lateness at 1 kHz), sigma aligned to the half-period age of "
             "the differenced velocity, exact flow of Phi_1, Phi_2; levant_bound 500: the "
             "smallest of 300, 500, 1000 that keeps the 2-link's contact switches within "
             "their 20 ms windows (lower L, less noise)")
_CONTROLLER = ("measured in docs/results/real_arm.md: exact flow of Phi_e2, and the estimate "
               "extrapolated one period ahead (zoh_lead = h: half a period of estimate age, "
               "half of zero-order hold), which removes the s_ec offset of the sampled loop")

_DRIVE_SENSOR = {"encoder_counts": 1 << 20, "velocity": "difference", "delay": 0,
                 "actuation_delay": 0, "torque_quantum": 174.0 / 65536}


def _drive_observer(h: float) -> dict[str, Any]:
    return {"rate_source": "levant_filtering", "levant_bound": 500.0,
            "implicit_injection": True, "implicit_gain_update": True, "residual_delay": h / 2,
            "phi_step": "exact"}




def _drive_controller(h: float) -> dict[str, Any]:
    return {"phi_step": "exact", "zoh_lead": h}

PRESETS: dict[str, DrivePreset] = {
    "ideal": DrivePreset("the paper's world: exact q and q-dot, h = 1e-4 s (nothing changed)"),
    "drive_1khz": DrivePreset(
        "torque control at 1 kHz (Franka FCI, KUKA FRI) from a 20-bit encoder",
        control_period=1e-3, plant_step=1e-4, sensor=_DRIVE_SENSOR,
        observer_params=_drive_observer(1e-3), controller_params=_drive_controller(1e-3),
        sources={"control_period": "Franka FCI: real-time commands at 1 kHz (libfranka "
                                   "documentation, frankaemika.github.io/docs)",
                 "encoder_counts": _ENCODER, "velocity": _VELOCITY,
                 "delay": "assumed: the state of the current packet (0 periods)",
                 "actuation_delay": "assumed: applied in the period it is sent (0 periods; "
                                    "the zero-order hold is the only lag)",
                 "torque_quantum": _TORQUE, "observer_params": _OBSERVER,
                 "controller_params": _CONTROLLER}),
    "drive_500hz": DrivePreset(
        "torque control at 500 Hz (UR e-Series RTDE) from a 20-bit encoder",
        control_period=2e-3, plant_step=1e-4, sensor=_DRIVE_SENSOR,
        observer_params=_drive_observer(2e-3), controller_params=_drive_controller(2e-3),
        sources={"control_period": "UR RTDE: up to 500 Hz on e-Series controllers (Universal "
                                   "Robots RTDE guide, docs.universal-robots.com)",
                 "encoder_counts": _ENCODER, "velocity": _VELOCITY,
                 "delay": "assumed: 0 periods", "actuation_delay": "assumed: 0 periods",
                 "torque_quantum": _TORQUE, "observer_params": _OBSERVER,
                 "controller_params": _CONTROLLER}),
}


def describe_presets() -> list[str]:
    """Lines for ``atc-sim list --params``: each preset, its values and their sources."""
    lines = []
    for name, preset in PRESETS.items():
        lines.append(f"  {name:20s} {preset.description}")
        values: dict[str, Any] = {}
        if preset.control_period is not None:
            values["control_period"] = preset.control_period
            values["plant_step"] = preset.plant_step
        values.update(preset.sensor)
        values.update({f"observer_params.{k}": v for k, v in preset.observer_params.items()})
        values.update({f"controller_params.{k}": v
                       for k, v in preset.controller_params.items()})
        for key, value in values.items():
            base = key.split(".")[0]
            source = preset.sources.get(key, preset.sources.get(base, ""))
            lines.append(f"      {key} = {value!r}  ({source})" if source else
                         f"      {key} = {value!r}")
    return lines


def expand_preset(values: dict[str, Any]) -> dict[str, Any]:
    """The configuration fields ``values`` with its ``[sensor] preset`` filled in.

    Idempotent: a configuration already expanded expands to itself.
    """
    from .exceptions import ParameterError

    sensor = dict(values.get("sensor") or {})
    name = sensor.get("preset", "ideal")
    if name not in PRESETS:
        raise ParameterError("preset", name, f"one of {list(PRESETS)}", "sensor")
    preset = PRESETS[name]
    out = dict(values)
    out["sensor"] = {**preset.sensor, **sensor}
    if preset.control_period is not None and values.get("control_period") in (
            None, DEFAULT_CONTROL_PERIOD) and values.get("plant_step") is None:
        out["control_period"] = preset.control_period
        out["plant_step"] = preset.plant_step
    for block, table in (("observer", preset.observer_params),
                         ("controller", preset.controller_params)):
        if table and values.get(block, "arbitrary_time") == "arbitrary_time":
            out[f"{block}_params"] = {**table, **dict(values.get(f"{block}_params") or {})}
    return out
