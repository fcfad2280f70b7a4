"""``identify``: from a recording to the identified model (the steps of the package docstring)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..model import RobotModel
from . import checks
from .base_parameters import BaseParameters, model_base_parameters
from .dataset import Dataset, prepare
from .estimation import (
    PRIOR_WEIGHT,
    Equations,
    Estimate,
    condition_number,
    equations,
    estimate,
    friction_model,
    predict,
    rms_per_joint,
)
from .filtering import FilterSettings
from .friction import FrictionModel
from .recording import read_recording
from .urdf_output import child_parameters, identified_urdf

DEFAULT_COULOMB_VELOCITY = 1e-3  # [rad/s], the plant's default smoothing


@dataclass(frozen=True)
class IdentifySettings:
    """Options of ``atc-sim identify`` (see its --help)."""

    filter: FilterSettings = field(default_factory=FilterSettings)
    coulomb_velocity: float = DEFAULT_COULOMB_VELOCITY
    offset: bool = False
    decimation: int = 0
    max_condition: float = checks.MAX_CONDITION
    prior_weight: float = PRIOR_WEIGHT


@dataclass
class Fit:
    """One recording's equations and predictions (identification or validation data)."""

    source: str
    data: Dataset
    eq: Equations
    predicted_ls: np.ndarray
    predicted: np.ndarray

    @property
    def measured(self) -> np.ndarray:
        """The filtered measured torque (N, nv) [N m]."""
        return self.data.tau


@dataclass
class Identification:
    """Everything ``identify`` found; :mod:`.outputs` writes it."""

    model: RobotModel
    settings: IdentifySettings
    base: BaseParameters
    estimate: Estimate
    friction: FrictionModel
    condition: float
    fit: Fit
    links: list[str]
    theta_child: np.ndarray
    validation: Fit | None = None

    @property
    def urdf(self) -> str:
        """model.urdf's text."""
        return identified_urdf(self.model, self.links, self.theta_child)

    def rms(self, fit: Fit, consistent: bool = True) -> np.ndarray:
        """Residual torque RMS per joint [N m]."""
        return rms_per_joint(fit.measured, fit.predicted if consistent else fit.predicted_ls)

    def body_masses(self) -> dict[str, float]:
        """Identified mass of every body [kg], by joint."""
        return {str(self.model.model.names[j]): float(self.estimate.theta[10 * (j - 1)])
                for j in range(1, self.model.model.njoints)}


def _fit(model: RobotModel, path: str | Path, settings: IdentifySettings,
         base: BaseParameters) -> tuple[Dataset, Equations]:
    rec = read_recording(path, model)
    checks.check_signals(rec, model, min_duration=4 * settings.filter.edge + 1.0)
    data = prepare(rec, model, settings.filter, settings.coulomb_velocity, settings.decimation)
    eq = equations(model, data, base, settings.offset)
    checks.check_rows(eq.A.shape[0], eq.A.shape[1], str(path))
    return data, eq


def identify(model: RobotModel, recording: str | Path,
             settings: IdentifySettings | None = None,
             validation: str | Path | None = None) -> Identification:
    """Identify ``model``'s base parameters and friction from a recording.

    Raises:
        ConfigError: a bad recording (too short, NaN, saturated, still joints, other joints,
            not exciting), before any fit.
    """
    settings = settings or IdentifySettings()
    base = model_base_parameters(model)
    data, eq = _fit(model, recording, settings, base)
    cond = condition_number(eq.A)
    checks.check_excitation(cond, settings.max_condition, str(recording))
    val = _fit(model, validation, settings, base) if validation is not None else None
    links, prior, rest = child_parameters(model)
    est = estimate(eq, base, model.joint_names, settings.offset, prior, rest,
                   settings.prior_weight)
    friction = friction_model(est.x_consistent, base, model.joint_names,
                              settings.coulomb_velocity, settings.offset)
    theta_child = est.theta - rest
    nv = model.nv

    def fit_of(source: str, d: Dataset, e: Equations) -> Fit:
        return Fit(source, d, e, predict(e, est.x_ls, nv), predict(e, est.x_consistent, nv))

    return Identification(model, settings, base, est, friction, cond,
                          fit_of(str(recording), data, eq), links, theta_child,
                          fit_of(str(validation), *val) if val is not None else None)


def identified_model(result: Identification) -> pin.Model:
    """A copy of the Pinocchio model with the identified bodies (for checks and tests)."""
    m = pin.Model(result.model.model)
    for j in range(1, m.njoints):
        m.inertias[j] = pin.Inertia.FromDynamicParameters(
            result.estimate.theta[10 * (j - 1):10 * j])
    return m


def summary(result: Identification) -> dict[str, Any]:
    """The numbers of identification.json (parameters, errors, fit quality)."""
    est, base = result.estimate, result.base
    nv, names = result.model.nv, result.model.joint_names
    params = []
    for k, name in enumerate(est.names):
        row = {"name": name, "value": float(est.x_ls[k]), "std_error": float(est.se[k]),
               "consistent": float(est.x_consistent[k])}
        if k < base.count:
            row["combination"] = base.label(k)
        params.append(row)

    def per_joint(values: np.ndarray) -> dict[str, float]:
        return {n: float(v) for n, v in zip(names, values)}

    fits: dict[str, Any] = {"identification": {
        "source": result.fit.source, "samples": result.fit.data.n_samples,
        "decimation": result.fit.data.decimation,
        "rms_ls": per_joint(result.rms(result.fit, False)),
        "rms": per_joint(result.rms(result.fit))}}
    if result.validation is not None:
        fits["validation"] = {"source": result.validation.source,
                              "samples": result.validation.data.n_samples,
                              "rms_ls": per_joint(result.rms(result.validation, False)),
                              "rms": per_joint(result.rms(result.validation))}
    return {
        "schema": "arbitrary-time/identification", "schema_version": 1,
        "robot": result.model.name, "joint_names": list(names), "nv": nv,
        "filter": result.settings.filter.to_dict(),
        "coulomb_velocity": result.settings.coulomb_velocity,
        "offset": result.settings.offset, "prior_weight": result.settings.prior_weight,
        "condition_number": result.condition, "base_parameter_count": base.count,
        "regrouping": base.regrouping(), "parameters": params,
        "consistent_cost_ratio": est.cost_ratio, "consistent_evaluations": est.iterations,
        "residual_sigma_ls": per_joint(est.sigma), "fits": fits,
        "bodies": {str(result.model.model.names[j]): {
            "child_link": result.links[j - 1],
            "theta": [float(v) for v in est.theta[10 * (j - 1):10 * j]]}
            for j in range(1, result.model.model.njoints)},
        "friction": {"viscous": per_joint(result.friction.viscous),
                     "coulomb": per_joint(result.friction.coulomb),
                     "offset": per_joint(result.friction.offset)},
        "load": {**result.model.load_options, "lock": list(result.model.locked_joints),
                 "gravity": result.model.gravity},
    }
