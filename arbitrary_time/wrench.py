r"""The contact force implied by an estimated joint torque.

With :math:`\tau_{ext} = J^T f` at a frame, the least-squares force is
:math:`\hat f = (J^T)^+ \hat\tau_{ext}` [N], J the frame's linear Jacobian in world axes.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .model import RobotModel


def estimated_contact_force(model: RobotModel, q: np.ndarray, tau_ext_hat: np.ndarray,
                            frame: str) -> np.ndarray:
    """Least-squares contact force at ``frame`` for each sample, shape (N, 3) [N].

    Args:
        model: the robot.
        q: configurations, shape (N, nq).
        tau_ext_hat: estimated external joint torques, shape (N, nv) [N m].
        frame: the contact frame's name.
    """
    fid = model.frame_id(frame)
    data = model.model.createData()
    out = np.zeros((len(q), 3))
    for k, (qk, tk) in enumerate(zip(q, tau_ext_hat)):
        J = pin.computeFrameJacobian(model.model, data, qk, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        out[k] = np.linalg.lstsq(J.T, tk, rcond=None)[0]
    return out
