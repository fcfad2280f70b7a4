r"""The stacked regressor of the arm's dynamics, linear in its parameters.

Per sample, Pinocchio's ``computeJointTorqueRegressor`` gives :math:`Y(q,\dot q,\ddot q)`
(nv × 10 n_b) with :math:`M\ddot q + C\dot q + G = Y\theta`, θ the 10 inertial parameters of
every moving body in its joint frame, ``[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz,
I_zz]`` (inertia about the joint origin). Friction adds per joint the columns of
:math:`\tau = Y\theta - \tau_f`, i.e. :math:`+\dot q_i` (viscous b_i), :math:`+\tanh(\dot q_i /
v_s)` (Coulomb f_c,i, filtered as the torque) and optionally :math:`+1` (offset o_i), see
:mod:`.friction`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..model import RobotModel

INERTIAL_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
FRICTION_KINDS = ("viscous", "coulomb", "offset")


def body_names(model: RobotModel) -> list[str]:
    """The joint moving each body of the Pinocchio model, in parameter order."""
    return [str(model.model.names[j]) for j in range(1, model.model.njoints)]


def inertial_parameter_names(model: RobotModel) -> list[str]:
    """``<joint>.<parameter>`` for every column of :func:`inertial_regressor`."""
    return [f"{body}.{p}" for body in body_names(model) for p in INERTIAL_NAMES]


def standard_parameters(model: RobotModel) -> np.ndarray:
    """θ of the model's bodies, shape (10 n_b,)."""
    return np.concatenate([model.model.inertias[j].toDynamicParameters()
                           for j in range(1, model.model.njoints)])


def inertial_regressor(model: RobotModel, q: np.ndarray, dq: np.ndarray,
                       ddq: np.ndarray) -> np.ndarray:
    """Y at N samples, shape (N, nv, 10 n_b): τ_k = Y[k] θ [N m]."""
    m = model.model
    data = m.createData()
    out = np.empty((len(q), model.nv, 10 * (m.njoints - 1)))
    for k in range(len(q)):
        out[k] = pin.computeJointTorqueRegressor(m, data, q[k], dq[k], ddq[k])
    return out


def friction_regressor(dq: np.ndarray, coulomb: np.ndarray, offset: bool) -> np.ndarray:
    """Friction columns at N samples, shape (N, nv, k nv), k = 2 or 3 (with the offset);
    column ``kind * nv + i`` belongs to joint i. ``coulomb`` is the Coulomb shape
    tanh(q̇/v_s) (filtered, see :mod:`.filtering`), shape (N, nv).
    """
    n, nv = dq.shape
    kinds = 3 if offset else 2
    out = np.zeros((n, nv, kinds * nv))
    idx = np.arange(nv)
    out[:, idx, idx] = dq
    out[:, idx, nv + idx] = coulomb
    if offset:
        out[:, idx, 2 * nv + idx] = 1.0
    return out


def friction_parameter_names(joint_names: tuple[str, ...], offset: bool) -> list[str]:
    """``<joint>.<kind>`` for every column of :func:`friction_regressor`."""
    kinds = FRICTION_KINDS if offset else FRICTION_KINDS[:2]
    return [f"{j}.{k}" for k in kinds for j in joint_names]
