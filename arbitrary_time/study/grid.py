"""The robustness study's grid: axes of real-world error, observer and controller variants.

Each axis moves one knob away from the nominal paper setting (the others stay nominal); a
*pair* varies two axes together. Every cell runs for every (observer variant, controller).
Numeric axes take numbers; the *categorical* axes (``preset``, ``velocity``, ``engine``) take
names. The quick grid runs the numeric axes only unless ``--axes`` names a categorical one
(then its quick values), so ``--quick`` stays the few-minute grid of docs/study.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Union

import numpy as np

from ..config import SimulationConfig
from ..paper.experiments import paper_config

PLANT_STEP = 1e-4  # [s], the plant's step under every control period
DRIVE_ENCODER = 1 << 20  # counts/rev under the velocity axis: the drive presets' encoder
Knob = Union[float, str]  # a value of an axis: a number, or a name on a categorical axis


def knob_text(value: Knob) -> str:
    """A knob value as the cell names, the CSV and the report print it (%g for numbers)."""
    return value if isinstance(value, str) else f"{value:g}"


def _plant(config: SimulationConfig, **changes: Any) -> SimulationConfig:
    return config.replace(plant={**config.plant, **changes})


def _sensor(config: SimulationConfig, **changes: Any) -> SimulationConfig:
    return config.replace(sensor={**config.sensor, **changes})


def _encoder(config: SimulationConfig, counts: float) -> SimulationConfig:
    """An encoder of ``counts`` per revolution; a drive without a tachometer differences
    its positions for q̇ (sensor ``velocity = "difference"``), so both come together.
    """
    if not counts:
        return config
    return _sensor(config, encoder_counts=int(counts), velocity="difference")


def _velocity_chain(config: SimulationConfig, chain: Knob) -> SimulationConfig:
    """The velocity chain (``velocity_chain``: difference, lowpass, levant, kalman, with the
    sensor's default filter parameters) on the drive presets' 20-bit encoder; ``exact``: the
    true q and q̇.
    """
    if chain == "exact":
        return config
    return _sensor(config, encoder_counts=DRIVE_ENCODER, velocity=str(chain))


def _preset(config: SimulationConfig, name: Knob) -> SimulationConfig:
    """A drive preset (``drive_presets``): its control period, sensing and discretization;
    the cell's observer variant keeps its own ṗ source (explicit keys win over the preset's).
    """
    return config if name == "ideal" else _sensor(config, preset=str(name))


def _engine(config: SimulationConfig, engine: Knob) -> SimulationConfig:
    """The plant's physics engine (``[plant] engine``); the blocks keep the Pinocchio model."""
    return config if engine == "pinocchio" else _plant(config, engine=str(engine))


@dataclasses.dataclass(frozen=True)
class Axis:
    """One knob: its name, label, unit, the values of the full and the quick grid.

    ``in_quick``: the quick grid runs it by default (False: only when ``--axes`` names it).
    """

    name: str
    label: str
    full: tuple[Any, ...]
    quick: tuple[Any, ...]
    nominal: Any
    apply: Callable[[SimulationConfig, Any], SimulationConfig]
    log: bool = False
    in_quick: bool = True

    @property
    def categorical(self) -> bool:
        """True when the values are names (a preset, a chain, an engine), not numbers."""
        return isinstance(self.nominal, str)


AXES: dict[str, Axis] = {a.name: a for a in (
    Axis("mass_error", "plant mass error [%]", (-20, -10, 0, 10, 20), (-20, 0, 20), 0,
         lambda c, v: _plant(c, mass_scale=1 + v / 100)),
    Axis("payload", "payload at the tool [kg]", (0, 0.1, 0.25, 0.5, 1), (0, 0.1), 0,
         lambda c, v: _plant(c, payload_mass=float(v))),
    Axis("friction", "joint friction b [N m s/rad] = f_c [N m]", (0, 0.1, 0.5, 2), (0, 0.5), 0,
         lambda c, v: _plant(c, viscous_friction=float(v), coulomb_friction=float(v))),
    Axis("noise_dq", "velocity noise std [rad/s]", (0, 1e-5, 1e-4, 1e-3), (0, 1e-4), 0,
         lambda c, v: _sensor(c, noise_dq=float(v)), log=True),
    Axis("noise_q", "position noise std [rad]", (0, 1e-6, 1e-5, 1e-4), (0, 1e-5), 0,
         lambda c, v: _sensor(c, noise_q=float(v)), log=True),
    Axis("encoder", "encoder counts per revolution, velocity differenced (0 = exact q, q̇)",
         (0, 2 ** 20, 2 ** 16, 2 ** 12), (0, 2 ** 16), 0, _encoder),
    Axis("delay", "measurement delay [control periods]", (0, 1, 2, 5), (0, 1), 0,
         lambda c, v: _sensor(c, delay=int(v))),
    Axis("control_period", "control period h [s] (plant step 1e-4 s)",
         (1e-4, 2e-4, 5e-4, 1e-3, 2e-3), (1e-4, 1e-3), 1e-4,
         lambda c, v: c.replace(control_period=float(v), plant_step=PLANT_STEP), log=True),
    Axis("preset", "drive preset (rate, 20-bit encoder, differenced q̇, discretization)",
         ("ideal", "drive_1khz", "drive_500hz"), ("ideal", "drive_1khz"), "ideal", _preset,
         in_quick=False),
    Axis("velocity", "velocity chain on a 20-bit encoder (exact = true q, q̇)",
         ("exact", "difference", "lowpass", "levant", "kalman"), ("exact", "levant"), "exact",
         _velocity_chain, in_quick=False),
    Axis("engine", "plant engine (the blocks keep the Pinocchio model)",
         ("pinocchio", "mujoco"), ("pinocchio", "mujoco"), "pinocchio", _engine,
         in_quick=False),
)}

#: axis pairs drawn as 2-D heat maps (full grid; the quick grid draws the first)
PAIRS: tuple[tuple[str, str], ...] = (("mass_error", "control_period"),
                                      ("noise_dq", "control_period"))


@dataclasses.dataclass(frozen=True)
class Variant:
    """An observer configuration of the study: label, observer name and its parameters
    (``matched``: the momentum observer's gain from :func:`matched_momentum_gain`).
    """

    label: str
    observer: str
    params: tuple[tuple[str, Any], ...] = ()
    ablation: bool = False
    matched: bool = False


def matched_momentum_gain(base: SimulationConfig) -> float:
    r"""The momentum observer's gain K [1/s] matched to the arbitrary-time observer's designed
    settling time T_o2: its error decays as :math:`E_0 e^{-Kt}`, so it enters the force band
    ε by T_o2 from the same start when :math:`K = \ln(E_0/ε)/T_o2`, with
    :math:`E_0 = \max(\|τ_{ext}(0)\|, e\,ε)` the nominal run's initial external torque.
    """
    from ..metrics import BANDS
    from ..observers import ArbitraryTimeParams
    from ..simulation import simulate

    t_o2 = float(ArbitraryTimeParams.from_mapping(
        base.observer_params if base.observer == "arbitrary_time" else {}).T_o2)
    band = BANDS["force_error"][0]
    first = simulate(base.replace(duration=2 * base.control_period, record_every=1))
    e0 = max(float(np.linalg.norm(first["tau_ext"][0])), math.e * band)
    return math.log(e0 / band) / t_o2


VARIANTS: tuple[Variant, ...] = (
    Variant("AT / backward_difference", "arbitrary_time",
            (("rate_source", "backward_difference"),)),
    Variant("AT / sliding_mode", "arbitrary_time", (("rate_source", "sliding_mode"),)),
    Variant("AT / levant", "arbitrary_time", (("rate_source", "levant"),)),
    Variant("AT / levant_filtering", "arbitrary_time", (("rate_source", "levant_filtering"),)),
    Variant("AT / oracle (ablation)", "arbitrary_time", (("rate_source", "oracle"),),
            ablation=True),
    Variant("momentum", "momentum"),  # its default gain K = 50 1/s, as in the paper comparison
    Variant("momentum / matched T_o2", "momentum", matched=True),
)
QUICK_VARIANTS = ("AT / backward_difference", "AT / levant", "momentum",
                  "momentum / matched T_o2")
CONTROLLERS = ("arbitrary_time", "computed_torque")
QUICK_CONTROLLERS = ("arbitrary_time",)


@dataclasses.dataclass(frozen=True)
class Cell:
    """One point of the grid: the knob values that differ from nominal, per (variant, ctrl).

    Attributes:
        setting: ((axis name, value), ...) sorted by axis; () is the nominal cell.
        variant: the observer variant's label; controller: the controller's name.
    """

    setting: tuple[tuple[str, Knob], ...]
    variant: str
    controller: str

    @property
    def name(self) -> str:
        """A unique, file-safe key of the cell."""
        knobs = "_".join(f"{a}={knob_text(v)}" for a, v in self.setting) or "nominal"
        obs = self.variant.replace(" / ", "-").replace(" ", "").replace("(", "").replace(")", "")
        return f"{obs}__{self.controller}__{knobs}"


def base_config(robot: str, duration: float) -> SimulationConfig:
    """The nominal setting: the paper's experiment (Section IV) on the 2-link arms, the default
    run (sinusoid about home, restoring joint spring) on any other robot or URDF.
    """
    if robot in ("twolink", "twolink_liu"):
        return paper_config(duration).replace(robot=robot)
    return SimulationConfig(robot=robot, duration=duration)


def default_axes(quick: bool) -> tuple[str, ...]:
    """The axes a study runs when ``--axes`` is not given: all of them in the full grid, the
    numeric ones (``in_quick``) in the quick grid.
    """
    return tuple(a.name for a in AXES.values() if a.in_quick or not quick)


def settings(quick: bool, axes: tuple[str, ...] | None = None
             ) -> list[tuple[tuple[str, Knob], ...]]:
    """Every distinct knob setting of the grid (nominal values dropped, duplicates merged)."""
    names = tuple(axes) if axes else default_axes(quick)
    out: list[tuple[tuple[str, Knob], ...]] = [()]
    for name in names:
        ax = AXES[name]
        for v in (ax.quick if quick else ax.full):
            out.append(_setting({name: v}))
    pairs = PAIRS[:1] if quick else PAIRS
    for a, b in pairs:
        if a in names and b in names:
            for va in (AXES[a].quick if quick else AXES[a].full):
                for vb in (AXES[b].quick if quick else AXES[b].full):
                    out.append(_setting({a: va, b: vb}))
    return list(dict.fromkeys(out))


def _setting(values: dict[str, Knob]) -> tuple[tuple[str, Knob], ...]:
    return tuple(sorted((k, v) for k, v in values.items() if v != AXES[k].nominal))


def cells(quick: bool, axes: tuple[str, ...] | None = None) -> list[Cell]:
    """Every cell: settings × observer variants × controllers (pairs only for the AT
    controller and the backward-difference, levant and both momentum observers).
    """
    variants = [v.label for v in VARIANTS if not quick or v.label in QUICK_VARIANTS]
    controllers = QUICK_CONTROLLERS if quick else CONTROLLERS
    out = []
    for setting in settings(quick, axes):
        paired = len(setting) > 1
        for ctrl in controllers:
            for var in variants:
                if paired and (ctrl != "arbitrary_time" or var not in QUICK_VARIANTS):
                    continue
                out.append(Cell(setting, var, ctrl))
    return out


def cell_config(cell: Cell, base: SimulationConfig,
                momentum_gain: float | None = None) -> SimulationConfig:
    """The run of a cell: the nominal config with its knobs, observer and controller
    (``momentum_gain``: the matched variant's K, :func:`matched_momentum_gain` of ``base``
    when not given).
    """
    variant = next(v for v in VARIANTS if v.label == cell.variant)
    params = dict(variant.params)
    if variant.matched:
        params["gain"] = momentum_gain if momentum_gain is not None else \
            matched_momentum_gain(base)
    config = base.replace(observer=variant.observer, observer_params=params,
                          controller=cell.controller)
    for name, value in cell.setting:
        config = AXES[name].apply(config, value)
    return config
