r"""Desired trajectories :math:`q_d(t), \dot q_d(t), \ddot q_d(t)`, sampled before a run.

A reference is written in joint coordinates :math:`\theta` (one per degree of freedom) and
mapped to the configuration by :math:`q_d = q_{neutral} \oplus \theta_d`, so arms with
continuous joints (nq ≠ nv) work too.
"""

from __future__ import annotations

import abc
import csv
import io
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pinocchio as pin

from .block import Block, lookup
from .exceptions import ConfigError
from .files import read_text_bounded
from .model import RobotModel
from .parameters import Params, param, per_joint

MAX_CSV_BYTES = 64 * 2**20


class Reference(Block, abc.ABC):
    """Base class: subclasses give θ_d, θ̇_d, θ̈_d at an array of times."""

    @abc.abstractmethod
    def joint_coordinates(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """θ_d (N, nv) [rad or m], θ̇_d (N, nv), θ̈_d (N, nv) at times t (N,) [s]."""

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_d (N, nq), q̇_d (N, nv), q̈_d (N, nv) at times t (N,) [s]."""
        t = np.asarray(t, dtype=float)
        theta, dtheta, ddtheta = self.joint_coordinates(t)
        if self.model.is_vector_space:
            return theta, dtheta, ddtheta
        m = self.model.model
        q0 = pin.neutral(m)
        q = np.array([pin.integrate(m, q0, th) for th in theta])
        return q, dtheta, ddtheta

    def _per_joint(self, values: tuple, name: str) -> np.ndarray:
        return per_joint(values, name, self.model.nv, self.Params.owner)


class SinusoidParams(Params):
    """θ_d,i = c_i + a_i sin(2π f_i t + φ_i); center () = the robot's home posture."""

    owner = "reference.sinusoid"
    amplitude: tuple = param((0.2,), "nonneg", "rad", "amplitude per joint (1 or nv values)")
    frequency: tuple = param((0.2,), "nonneg", "Hz", "frequency per joint (1 or nv values)")
    phase: tuple = param((0.0,), "any", "rad", "phase per joint (1 or nv values)")
    center: tuple = param((), "any", "rad", "center posture in joint coordinates; () = home")


class JointSinusoid(Reference):
    """A sinusoid per joint about a posture, with analytic derivatives."""

    name = "sinusoid"
    description = "per-joint sinusoid about the home posture (amplitude, frequency, phase)"
    Params = SinusoidParams

    def __init__(self, model, params=None) -> None:
        super().__init__(model, params)
        p = self.params
        self.amplitude = self._per_joint(p.amplitude, "amplitude")
        self.omega = 2 * np.pi * self._per_joint(p.frequency, "frequency")
        self.phase = self._per_joint(p.phase, "phase")
        if p.center:
            self.center = self._per_joint(p.center, "center")
        else:
            self.center = model.difference(model.home(), model.neutral())

    def joint_coordinates(self, t):
        arg = np.outer(t, self.omega) + self.phase
        s, c = np.sin(arg), np.cos(arg)
        return (self.center + self.amplitude * s, self.amplitude * self.omega * c,
                -self.amplitude * self.omega ** 2 * s)


class PaperSinusoidParams(SinusoidParams):
    """paper-notes §5: q1d = 0.5 sin(0.35π t), q2d = 0.5 sin(0.2π t) about q = 0."""

    owner = "reference.paper"
    amplitude: tuple = param((0.5, 0.5), "nonneg", "rad", "amplitude per joint")
    frequency: tuple = param((0.175, 0.1), "nonneg", "Hz", "frequency per joint")
    phase: tuple = param((0.0, 0.0), "any", "rad", "phase per joint")
    center: tuple = param((0.0, 0.0), "any", "rad", "center posture")


class PaperSinusoid(JointSinusoid):
    """The paper's desired trajectories for the 2-link arm (paper-notes §5)."""

    name = "paper"
    description = "the paper's q_d = (0.5 sin 0.35πt, 0.5 sin 0.2πt) (2-joint arms)"
    Params = PaperSinusoidParams

    def __init__(self, model, params=None) -> None:
        if model.nv != 2:
            raise ConfigError(f"the paper's reference is for 2-joint arms; {model.name} has "
                              f"{model.nv} (use reference 'sinusoid')", "reference")
        super().__init__(model, params)


class CSVParams(Params):
    """A trajectory file: a header row, then columns t [s] and one per joint coordinate."""

    owner = "reference.csv"
    path: str = param("", doc="CSV file with columns t, theta_1..theta_nv")


class CSVTrajectory(Reference):
    """A trajectory read from CSV, interpolated by natural cubic splines (C² derivatives)."""

    name = "csv"
    description = "trajectory from a CSV file (t, one column per joint), cubic-spline derivatives"
    Params = CSVParams

    def __init__(self, model, params=None) -> None:
        super().__init__(model, params)
        path = Path(self.params.path)
        text = read_text_bounded(path, MAX_CSV_BYTES, "reference CSV", ConfigError)
        try:
            rows = list(csv.reader(io.StringIO(text, newline="")))
        except csv.Error as exc:
            raise ConfigError(f"the reference CSV is malformed: {exc}", str(path)) from exc
        try:
            data = np.array([[float(x) for x in r] for r in rows[1:] if r], dtype=float)
        except ValueError as exc:
            raise ConfigError(f"the reference CSV has a non-numeric value: {exc}",
                              str(path)) from exc
        n = model.nv
        if data.ndim != 2 or data.shape[0] < 2 or data.shape[1] != n + 1:
            raise ConfigError(f"expected a header and >= 2 rows of {n + 1} columns "
                              f"(t and {n} joints)", str(path))
        if not np.all(np.isfinite(data)) or np.any(np.diff(data[:, 0]) <= 0):
            raise ConfigError("times must be finite and strictly increasing", str(path))
        self.t, self.y = data[:, 0], data[:, 1:]
        # natural cubic spline (zero second derivative at both ends): a tridiagonal system,
        # solved by scipy in O(n) time and memory
        from scipy.interpolate import CubicSpline  # imported here: ~30 MB only CSV runs need

        self.spline = CubicSpline(self.t, self.y, axis=0, bc_type="natural")
        self.path = path

    def joint_coordinates(self, t):
        if t.size and (t[0] < self.t[0] - 1e-12 or t[-1] > self.t[-1] + 1e-12):
            raise ConfigError(f"the run spans [{t[0]:g}, {t[-1]:g}] s but the CSV covers "
                              f"[{self.t[0]:g}, {self.t[-1]:g}] s", str(self.path))
        t = np.clip(t, self.t[0], self.t[-1])  # the 1e-12 tolerance above: no extrapolation
        return self.spline(t), self.spline(t, 1), self.spline(t, 2)


REFERENCES: dict[str, type[Reference]] = {
    c.name: c for c in (PaperSinusoid, JointSinusoid, CSVTrajectory)
}


def make_reference(name: str, model: RobotModel,
                   params: Mapping[str, Any] | None = None) -> Reference:
    """Build a registered reference; unknown names list the registered ones."""
    return lookup(REFERENCES, name, "reference")(model, params)
