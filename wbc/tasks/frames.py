"""Errors and exact Jacobians of a frame's position and orientation, in world-
aligned or local axes: the pieces the frame tasks (pose, position,
orientation) stack.

Every function returns ``(e, J, ff)``: the error ``e`` (target - current), the
Jacobian ``J`` with ``de/dt = ff - J q'`` exactly (fixed axes of the target,
the frame's own axes moving with it), and the feed-forward ``ff`` of a moving
target.  Rows ``J q' = ff + K e`` then give ``e' = -K e``.

With ``R`` the frame's rotation, ``p`` its point, ``J_p`` the world Jacobian
of the point and ``J_ω`` the frame's angular Jacobian (world-aligned; local:
``R^T J_ω``):

- position, world axes: ``e = p_d - p``, ``J = J_p``, ``ff = v_d``;
- position, local axes: ``e = R^T (p_d - p)``, ``J = R^T J_p - [e]x R^T J_ω``,
  ``ff = R^T v_d`` (the axes turn with the frame: the second term);
- orientation, world axes: ``e = log3(R_d R^T)``, ``J = Jlog3(E) J_ω``,
  ``ff = Jlog3(E^T) ω_d`` with ``E = R_d R^T``;
- orientation, local axes: ``e = log3(R^T R_d)``, ``J = Jlog3(E^T) R^T J_ω``,
  ``ff = Jlog3(E) R_d^T ω_d`` with ``E = R^T R_d``.

``Jlog3`` is pinocchio's (the inverse of SO(3)'s right Jacobian); a target's
velocity ``(v_d, ω_d)`` is world-aligned (m/s, rad/s).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import pinocchio as pin

from wbc.robot.model import LWA, RobotModel, _skew

Axes = Literal["world", "local"]


def position_terms(robot: RobotModel, frame_id: int, point: np.ndarray | None,
                   p_d: np.ndarray, v_d: np.ndarray | None, axes: Axes
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(e, J, ff)`` of a point rigidly attached to a frame (``point`` in the frame,
    m; None: its origin) towards ``p_d`` (world, m); see the module docstring."""
    M = robot.data.oMf[frame_id]
    J6 = pin.getFrameJacobian(robot.model, robot.data, frame_id, LWA)
    if point is None:
        p = M.translation
        Jp = J6[:3]
    else:
        p = M.act(point)
        Jp = J6[:3] - _skew(p - M.translation) @ J6[3:]
    e = p_d - p
    if axes == "world":
        return e, Jp.copy(), (np.zeros(3) if v_d is None else np.asarray(v_d, float))
    Rt = M.rotation.T
    el = Rt @ e
    J = Rt @ Jp - _skew(el) @ (Rt @ J6[3:])
    return el, J, (np.zeros(3) if v_d is None else Rt @ v_d)


def orientation_terms(robot: RobotModel, frame_id: int, R_d: np.ndarray,
                      w_d: np.ndarray | None, axes: Axes
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(e, J, ff)`` of a frame's orientation towards ``R_d`` (world); see the
    module docstring."""
    M = robot.data.oMf[frame_id]
    R = M.rotation
    Jw = pin.getFrameJacobian(robot.model, robot.data, frame_id, LWA)[3:]
    if axes == "world":
        E = R_d @ R.T
        e = pin.log3(E)
        J = pin.Jlog3(E) @ Jw
        ff = np.zeros(3) if w_d is None else pin.Jlog3(E.T) @ w_d
        return e, J, ff
    E = R.T @ R_d
    e = pin.log3(E)
    J = pin.Jlog3(E.T) @ (R.T @ Jw)
    ff = np.zeros(3) if w_d is None else pin.Jlog3(E) @ (R_d.T @ w_d)
    return e, J, ff
