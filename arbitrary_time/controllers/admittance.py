r"""Admittance model (Eq. 2): reshapes the desired trajectory from the force estimate.

.. math:: M_d(\ddot q_r - \ddot q_d) + C_d(\dot q_r - \dot q_d) + K_d(q_r - q_d) = -\hat\tau_{ext}

integrated in :math:`z = q_r \ominus q_d` by explicit Euler at the control period;
:math:`\ddot q_r = \ddot q_d + \ddot z` is algebraic in the current estimate.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..block import ParamsInput, PeriodicBlock
from ..layout import view
from ..lazy_import import pin
from ..model import RobotModel
from ..parameters import Params, param, per_joint
from ..signals import Signals

LAYOUT = ("q_r", "dq_r", "ddq_r", "z", "dz", "Md", "Cd", "Kd")
Q_R, DQ_R, DDQ_R, Z, DZ, MD, CD, KD = range(8)


@njit(cache=True)
def _admittance_step(q_d, dq_d, ddq_d, tau_ext_hat, data, b, h, vector_space) -> None:
    q_r, dq_r, ddq_r = view(data, b, Q_R), view(data, b, DQ_R), view(data, b, DDQ_R)
    z, dz, md, cd, kd = view(data, b, Z), view(data, b, DZ), view(data, b, MD), \
        view(data, b, CD), view(data, b, KD)
    for i in range(dz.shape[0]):
        ddz = (-tau_ext_hat[i] - cd[i] * dz[i] - kd[i] * z[i]) / md[i]
        if vector_space:
            q_r[i] = q_d[i] + z[i]
        dq_r[i] = dq_d[i] + dz[i]
        ddq_r[i] = ddq_d[i] + ddz
        z[i] += h * dz[i]
        dz[i] += h * ddz


class AdmittanceParams(Params):
    """Desired inertia, damping and stiffness (diagonal; a scalar applies to every joint)."""

    owner = "admittance"
    Md: tuple = param((1.0,), "positive", "kg m^2", "desired inertia (diagonal)")
    Cd: tuple = param((20.0,), "nonneg", "N m s/rad", "desired damping (diagonal)")
    Kd: tuple = param((100.0,), "nonneg", "N m/rad", "desired stiffness (diagonal)")


class AdmittanceModel(PeriodicBlock):
    """Eq. (2) driven by the estimate; with ``enabled=False`` it passes q_d through.

    Attributes:
        signals: z, ż and the outputs q_r (nq), dq_r, ddq_r (nv).
    """

    name = "joint"
    description = "joint-space admittance of Eq. (2) driven by the force estimate (default)"
    task_space = False
    Params = AdmittanceParams
    LAYOUT = LAYOUT

    def __init__(self, model: RobotModel, control_period: float,
                 params: ParamsInput = None, enabled: bool = True) -> None:
        super().__init__(model, control_period, params)
        self.enabled = enabled
        n = model.nv
        self._diag = tuple(per_joint(getattr(self.params, k), k, n, AdmittanceParams.owner)
                           for k in ("Md", "Cd", "Kd"))
        if not enabled:
            self._diag = (np.ones(n), np.zeros(n), np.zeros(n))
        self.signals = Signals([("q_r", model.nq, True, "output"), ("dq_r", n, True, "output"),
                                ("ddq_r", n, False, "output"), ("z", n, False), ("dz", n, False),
                                ("Md", n, False, "constant"), ("Cd", n, False, "constant"),
                                ("Kd", n, False, "constant")])
        for name, values in zip(("Md", "Cd", "Kd"), self._diag):
            self.signals[name][:] = values
        self.q_r, self.dq_r, self.ddq_r, self._z, self._dz = (
            self.signals[k] for k in ("q_r", "dq_r", "ddq_r", "z", "dz"))
        self._bounds = self.signals.bounds(LAYOUT)
        self._zero = np.zeros(n)
        self._vector_space = model.is_vector_space
        self.reset()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params!r}, h={self.h}, enabled={self.enabled})"

    def reset(self) -> None:
        """z(0) = ż(0) = 0, i.e. q_r(0) = q_d(0) (paper-notes §11)."""
        self.signals.clear()

    def update(self, q_d: np.ndarray, dq_d: np.ndarray, ddq_d: np.ndarray,
               tau_ext_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference for this period: (q_r (nq,), dq_r (nv,), ddq_r (nv,)); advances z."""
        self.step(q_d, dq_d, ddq_d, tau_ext_hat)
        return self.q_r, self.dq_r, self.ddq_r

    def step(self, q_d: np.ndarray, dq_d: np.ndarray, ddq_d: np.ndarray,
             tau_ext_hat: np.ndarray) -> None:
        """:meth:`update` writing into ``q_r``, ``dq_r``, ``ddq_r`` (the simulator's hot path)."""
        if not self._vector_space:
            self.q_r[:] = pin.integrate(self.model.model, q_d, self._z)
        _admittance_step(q_d, dq_d, ddq_d, tau_ext_hat if self.enabled else self._zero,
                         self.signals.data, self._bounds, self.h, self._vector_space)

    def reference_step(self, q_d: np.ndarray, dq_d: np.ndarray, ddq_d: np.ndarray,
                       tau_ext_hat: np.ndarray) -> None:
        """Eq. (2) in numpy: z'' = Md^-1 (-tau_ext_hat - Cd z' - Kd z), z = q_r ⊖ q_d."""
        s = self.signals
        tau = tau_ext_hat if self.enabled else self._zero
        z, dz = s["z"].copy(), s["dz"].copy()
        ddz = (-tau - s["Cd"] * dz - s["Kd"] * z) / s["Md"]           # (2)
        s["q_r"][:] = q_d + z if self._vector_space \
            else pin.integrate(self.model.model, q_d, z)                # q_r = q_d ⊕ z
        s["dq_r"][:] = dq_d + dz
        s["ddq_r"][:] = ddq_d + ddz
        s["z"][:] = z + self.h * dz                                     # explicit Euler
        s["dz"][:] = dz + self.h * ddz
