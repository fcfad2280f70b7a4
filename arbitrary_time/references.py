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
from numba import njit

from .block import Block, lookup
from .exceptions import ConfigError, ParameterError
from .files import read_text_bounded
from .joint_ranges import rad_scale
from .lazy_import import pin
from .model import RobotModel
from .parameters import Params, param, per_joint

MAX_CSV_BYTES = 64 * 2**20


class Reference(Block, abc.ABC):
    """Base class: subclasses give θ_d, θ̇_d, θ̈_d at an array of times."""

    task_space = False  # True: a Cartesian reference for the task-space admittance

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
    amplitude: tuple = param((0.2,), "nonneg", "rad", "amplitude per joint (1 value [rad], "
                             "on prismatic joints scaled to their range; or nv values, each in "
                             "its joint's unit)")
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
        if len(p.amplitude) == 1:  # one value in rad: its share of a prismatic joint's range
            self.amplitude = self.amplitude * rad_scale(model)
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


MAX_CSV_VALUE = 1e6  # [s, rad or m] largest time or coordinate of a CSV reference
MIN_CSV_STEP = 1e-9  # [s] smallest time step between two CSV rows


class CSVParams(Params):
    """A trajectory file: a header row, then columns t [s] and one per joint coordinate."""

    owner = "reference.csv"
    path: str = param("", doc="CSV file with columns t, theta_1..theta_nv")


class _CSVSpline:
    """Columns of a CSV file (header, then t and ``width`` values per row) as a C² spline."""

    def __init__(self, path: Path, width: int, columns: str) -> None:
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
        if data.ndim != 2 or data.shape[0] < 2 or data.shape[1] != width + 1:
            raise ConfigError(f"expected a header and >= 2 rows of {width + 1} columns "
                              f"{columns}", str(path))
        if not np.all(np.isfinite(data)) or np.any(np.diff(data[:, 0]) <= 0):
            raise ConfigError("times must be finite and strictly increasing", str(path))
        if np.max(np.abs(data)) > MAX_CSV_VALUE or np.min(np.diff(data[:, 0])) < MIN_CSV_STEP:
            raise ConfigError(f"every value must be within ±{MAX_CSV_VALUE:g} (s, rad or m) and "
                              f"times at least {MIN_CSV_STEP:g} s apart", str(path))
        self.t, self.y = data[:, 0], data[:, 1:]
        self.m = natural_curvatures(self.t, np.ascontiguousarray(self.y))
        self.path = path

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if t.size and (t[0] < self.t[0] - 1e-12 or t[-1] > self.t[-1] + 1e-12):
            raise ConfigError(f"the run spans [{t[0]:g}, {t[-1]:g}] s but the CSV covers "
                              f"[{self.t[0]:g}, {self.t[-1]:g}] s", str(self.path))
        t = np.clip(t, self.t[0], self.t[-1])  # the 1e-12 tolerance above: no extrapolation
        return natural_spline(self.t, self.y, self.m, t)


@njit(cache=True)
def natural_curvatures(knots: np.ndarray, y: np.ndarray) -> np.ndarray:
    r"""Knot curvatures M (n, w) of the natural cubic spline through (knots (n,), y (n, w)).

    .. math:: h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1}
              = 6 (s_i - s_{i-1}), \quad M_0 = M_{n-1} = 0

    (h_i the knot spacings, s_i the chord slopes): a strictly diagonally dominant tridiagonal
    system, solved by the Thomas algorithm in O(n) time and memory.
    """
    n, w = y.shape
    m = np.zeros((n, w))
    c = np.zeros(n)  # the eliminated super-diagonal
    d = np.zeros((n, w))
    for i in range(1, n - 1):
        h0, h1 = knots[i] - knots[i - 1], knots[i + 1] - knots[i]
        pivot = 2.0 * (h0 + h1) - h0 * c[i - 1]
        c[i] = h1 / pivot
        for j in range(w):
            rhs = 6.0 * ((y[i + 1, j] - y[i, j]) / h1 - (y[i, j] - y[i - 1, j]) / h0)
            d[i, j] = (rhs - h0 * d[i - 1, j]) / pivot
    for i in range(n - 2, 0, -1):
        for j in range(w):
            m[i, j] = d[i, j] - c[i] * m[i + 1, j]
    return m


def natural_spline(knots: np.ndarray, y: np.ndarray, m: np.ndarray,
                   t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Value, first and second derivative of the cubic spline with knot curvatures ``m`` at
    ``t`` (inside the knots), each (len(t), w): on [t_i, t_{i+1}], with a = (t_{i+1} − t)/h_i,
    b = 1 − a, q = a y_i + b y_{i+1} + ((a³ − a) M_i + (b³ − b) M_{i+1}) h_i² / 6.
    """
    i = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
    h = (knots[i + 1] - knots[i])[:, None]
    a = (knots[i + 1][:, None] - t[:, None]) / h
    b = 1.0 - a
    q = a * y[i] + b * y[i + 1] + ((a ** 3 - a) * m[i] + (b ** 3 - b) * m[i + 1]) * h ** 2 / 6
    dq = (y[i + 1] - y[i]) / h + ((1 - 3 * a ** 2) * m[i] + (3 * b ** 2 - 1) * m[i + 1]) * h / 6
    return q, dq, a * m[i] + b * m[i + 1]


class CSVTrajectory(Reference):
    """A trajectory read from CSV, interpolated by natural cubic splines (C² derivatives)."""

    name = "csv"
    description = "trajectory from a CSV file (t, one column per joint), cubic-spline derivatives"
    Params = CSVParams

    def __init__(self, model, params=None) -> None:
        super().__init__(model, params)
        self._spline = _CSVSpline(Path(self.params.path), model.nv,
                                  f"(t and {model.nv} joints)")
        self.path, self.t = self._spline.path, self._spline.t

    def joint_coordinates(self, t):
        return self._spline(t)


# --- task-space references -------------------------------------------------------------------
class TaskReferenceParams(Params):
    """Shared by every task reference: the frame and the posture it starts from."""

    owner = "reference.task"
    frame: str = param("", doc="task frame; '' = the robot's end effector")
    posture: tuple = param((), "any", "rad", "start and null-space posture (joint "
                           "coordinates); () = home")


class TaskReference(Reference):
    r"""A desired position :math:`x_d(t), \dot x_d, \ddot x_d` [m, m/s, m/s²] of a frame (world
    axes), for the task-space admittance.

    :meth:`sample` returns the constant posture (the null-space target and the start
    configuration); :meth:`task_coordinates` the Cartesian reference. Positions given as
    offsets are relative to :attr:`origin`, the frame's position at the posture.
    """

    task_space = True
    Params = TaskReferenceParams

    def __init__(self, model, params=None) -> None:
        super().__init__(model, params)
        p = self.params
        self.frame = p.frame or model.default_ee_frame()
        self.frame_id = model.frame_id(self.frame)
        self.posture = self._per_joint(p.posture, "posture") if p.posture else \
            model.difference(model.home(), model.neutral())
        data = model.model.createData()
        q = model.integrate(model.neutral(), self.posture)
        pin.framesForwardKinematics(model.model, data, q)
        self.origin = data.oMf[self.frame_id].translation.copy()

    def joint_coordinates(self, t):
        z = np.zeros((len(t), self.model.nv))
        return self.posture + z, z, z.copy()

    @abc.abstractmethod
    def task_coordinates(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x_d (N, 3) [m], ẋ_d (N, 3) [m/s], ẍ_d (N, 3) [m/s²] at times t (N,) [s]."""

    def _vector(self, values: tuple, name: str) -> np.ndarray:
        if len(values) != 3:
            raise ParameterError(name, list(values), "3 values", self.Params.owner)
        return np.array(values, dtype=float)


def min_jerk(t: np.ndarray, t0: float, duration: float) -> tuple[np.ndarray, ...]:
    r"""Rest-to-rest time law :math:`s = 10u^3 - 15u^4 + 6u^5`, :math:`u = (t - t_0)/T` clipped
    to [0, 1]: s, ṡ [1/s], s̈ [1/s²] (C² at both ends).
    """
    u = np.clip((t - t0) / duration, 0.0, 1.0)
    inside = (t > t0) & (t < t0 + duration)
    s = u ** 3 * (10 - 15 * u + 6 * u ** 2)
    ds = np.where(inside, 30 * u ** 2 * (1 - u) ** 2 / duration, 0.0)
    dds = np.where(inside, 60 * u * (1 - u) * (1 - 2 * u) / duration ** 2, 0.0)
    return s, ds, dds


class SetpointParams(TaskReferenceParams):
    """A fixed target: the frame's position at the posture plus ``offset``."""

    owner = "reference.cartesian_setpoint"
    offset: tuple = param((0.0, 0.0, 0.0), "any", "m", "target minus the start position")


class CartesianSetpoint(TaskReference):
    """x_d = origin + offset for all t (the admittance spring pulls the tool there)."""

    name = "cartesian_setpoint"
    description = "task space: a fixed Cartesian target (offset from the start position)"
    Params = SetpointParams

    def task_coordinates(self, t):
        x = self.origin + self._vector(self.params.offset, "offset")
        z = np.zeros((len(t), 3))
        return x + z, z, z.copy()


class WaypointParams(TaskReferenceParams):
    """Rest-to-rest minimum-jerk segments between waypoints (offsets from the start)."""

    owner = "reference.waypoints"
    points: tuple = param((0.0, 0.0, 0.0), "any", "m",
                          "waypoint offsets, 3 values per point, flattened")
    times: tuple = param((0.0,), "nonneg", "s", "arrival time of each waypoint (increasing)")


class CartesianWaypoints(TaskReference):
    r"""Piecewise :math:`x_d = p_{i-1} + (p_i - p_{i-1})\,s(t)` with the min-jerk s between
    arrival times; before the first time x_d = p_0, after the last x_d = p_last.
    """

    name = "waypoints"
    description = "task space: minimum-jerk segments through waypoints (arrival times)"
    Params = WaypointParams

    def __init__(self, model, params=None) -> None:
        super().__init__(model, params)
        p = self.params
        if len(p.points) % 3 or len(p.points) // 3 != len(p.times) or not p.times:
            raise ParameterError("points", list(p.points),
                                 f"3 values per waypoint ({len(p.times)} times given)",
                                 self.Params.owner)
        self.times = np.array(p.times, dtype=float)
        if np.any(np.diff(self.times) <= 0):
            raise ParameterError("times", list(p.times), "strictly increasing",
                                 self.Params.owner)
        self.points = self.origin + np.array(p.points, dtype=float).reshape(-1, 3)

    def task_coordinates(self, t):
        x = np.repeat(self.points[:1], len(t), axis=0)
        dx, ddx = np.zeros_like(x), np.zeros_like(x)
        for i in range(1, len(self.times)):
            t0, dur = self.times[i - 1], self.times[i] - self.times[i - 1]
            s, ds, dds = min_jerk(t, t0, dur)
            step = self.points[i] - self.points[i - 1]
            x += np.outer(s, step)
            dx += np.outer(ds, step)
            ddx += np.outer(dds, step)
        return x, dx, ddx


class LineParams(TaskReferenceParams):
    """A straight segment from the start position, travelled once."""

    owner = "reference.line"
    end: tuple = param((0.1, 0.0, 0.0), "any", "m", "end point minus the start position")
    t0: float = param(0.5, "nonneg", "s", "departure time")
    move_time: float = param(2.0, "positive", "s", "travel time (minimum-jerk)")


class CartesianLine(TaskReference):
    """x_d = origin + end · s(t), s the minimum-jerk law from t0 over move_time."""

    name = "line"
    description = "task space: a straight line from the start position (minimum-jerk)"
    Params = LineParams

    def task_coordinates(self, t):
        end = self._vector(self.params.end, "end")
        s, ds, dds = min_jerk(t, self.params.t0, self.params.move_time)
        return self.origin + np.outer(s, end), np.outer(ds, end), np.outer(dds, end)


class CircleParams(TaskReferenceParams):
    """A circle through the start position, in the plane normal to ``normal``."""

    owner = "reference.circle"
    radius: float = param(0.05, "positive", "m", "radius")
    frequency: float = param(0.2, "positive", "Hz", "revolutions per second")
    normal: tuple = param((0.0, 0.0, 1.0), "any", "", "normal of the circle's plane")
    toward: tuple = param((1.0, 0.0, 0.0), "any", "",
                          "direction from the start position to the centre (in the plane)")


class CartesianCircle(TaskReference):
    r""":math:`x_d = c + r(-\cos\omega t\,u + \sin\omega t\,v)`, c = origin + r u, v = n × u:
    the circle starts at the start position, moving at rω along v.
    """

    name = "circle"
    description = "task space: a circle in a plane through the start position"
    Params = CircleParams

    def __init__(self, model, params=None) -> None:
        super().__init__(model, params)
        p = self.params
        n = self._vector(p.normal, "normal")
        u = self._vector(p.toward, "toward")
        u = u - (u @ n) * n / max(n @ n, 1e-300)
        if np.linalg.norm(n) < 1e-12 or np.linalg.norm(u) < 1e-12:
            raise ParameterError("toward", list(p.toward), "not parallel to the normal, "
                                 "neither zero", self.Params.owner)
        n, u = n / np.linalg.norm(n), u / np.linalg.norm(u)
        self.u, self.v = u, np.cross(n, u)
        self.radius = float(p.radius)
        self.omega = 2 * np.pi * p.frequency
        self.center = self.origin + self.radius * u

    def task_coordinates(self, t):
        r, w = self.radius, self.omega
        c, s = np.cos(w * t)[:, None], np.sin(w * t)[:, None]
        x = self.center + r * (-c * self.u + s * self.v)
        dx = r * w * (s * self.u + c * self.v)
        ddx = r * w ** 2 * (c * self.u - s * self.v)
        return x, dx, ddx


class PoseCSVParams(TaskReferenceParams):
    """A file of positions: a header row, then columns t [s], x, y, z [m] (world axes)."""

    owner = "reference.pose_csv"
    path: str = param("", doc="CSV file with columns t, x, y, z (absolute, world axes)")


class PoseCSV(TaskReference):
    """Task positions read from CSV, interpolated by natural cubic splines (C²)."""

    name = "pose_csv"
    description = "task space: positions from a CSV file (t, x, y, z), cubic splines"
    Params = PoseCSVParams

    def __init__(self, model, params=None) -> None:
        super().__init__(model, params)
        self._spline = _CSVSpline(Path(self.params.path), 3, "(t, x, y, z)")

    def task_coordinates(self, t):
        return self._spline(t)


REFERENCES: dict[str, type[Reference]] = {
    c.name: c for c in (PaperSinusoid, JointSinusoid, CSVTrajectory, CartesianSetpoint,
                        CartesianLine, CartesianCircle, CartesianWaypoints, PoseCSV)
}


def make_reference(name: str, model: RobotModel,
                   params: Mapping[str, Any] | None = None) -> Reference:
    """Build a registered reference; unknown names list the registered ones."""
    return lookup(REFERENCES, name, "reference")(model, params)


# The "function" block wraps a user function; it lives in user_functions, which needs this
# module complete, and registers itself here on import (so every reader of the registry sees it).
from . import user_functions  # noqa: E402, F401
