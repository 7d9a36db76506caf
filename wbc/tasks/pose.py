"""EE pose tracking, the top-priority task (A17-A18).

``J_e q' = x'_d + K_e e_x`` with the SE(3) log error
``e_x = log6(oMe^-1 oMd)``: the twist, in the EE frame, that brings the EE
onto the target ``oMd`` in unit time (NOTES section 3: a log-map error rather
than the paper's Euler-angle difference).  The target is the DMP pose ``x_d``
plus the admittance offset ``Δx`` of (A14) added to its translation (world
frame, m): ``x^_d = x_d + Δx``.

Exact derivatives: with ``M = oMe^-1 oMd`` and the EE body twist ``ν_e = J_local q'``,
``e' = Jlog6(M) ν_d - Jlog6(M) Ad(M^-1) J_local q'``, so the task Jacobian is
``J = Jlog6(M) Ad(M^-1) J_local`` (6 x nv) and the feed-forward is
``Jlog6(M) ν_d``, ``ν_d`` the target's body twist (its world-aligned linear and
angular velocity rotated into the target frame).  Computed as
``J = Jlog6(M^-1) J_local``, by the identity ``Jr^-1(ξ) Ad(exp(-ξ)) = Jr^-1(-ξ)``
of the SE(3) log (one product and no adjoint), with ``e = -log6(M^-1)``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wbc.robot.model import LOCAL, RobotModel
from wbc.tasks.base import Task, TickContext


class PoseTask(Task):
    """6-D EE pose task.

    Args:
        frame: the EE frame name.
        gain: ``K_e`` (1/s), a scalar or 6 values (linear xyz, angular xyz).
        weight: per-row cost weights (6 values or a scalar), for soft use.
    """

    def __init__(self, robot: RobotModel, frame: str, gain: float | np.ndarray = 5.0,
                 weight: float | np.ndarray = 1.0, name: str = "pose") -> None:
        self.name = name
        self.frame = frame
        self.frame_id = robot.frame_id(frame)
        self.gain = np.broadcast_to(np.asarray(gain, dtype=float), (6,)).copy()
        rw = np.broadcast_to(np.asarray(weight, dtype=float), (6,)).copy()
        #: per-row cost weights, or None when all are 1
        self.row_weight = None if np.all(rw == 1.0) else rw
        #: oMd without offset (world); None holds the pose found at the first tick
        self.target: pin.SE3 | None = None
        self._desired: pin.SE3 | None = None   # cache of x^_d
        self.target_velocity = np.zeros(6)             # [v; ω] world-aligned (m/s, rad/s)
        self.offset = np.zeros(3)                      # Δx, world frame (m)
        self._M: pin.SE3 | None = None

    def set_target(self, pose: pin.SE3, velocity: np.ndarray | None = None) -> None:
        """Target pose ``x_d`` (world) and its velocity ``x'_d`` ([v; ω], world-aligned;
        m/s, rad/s).  Called every tick, so it only stores: the target's body twist
        is formed where the rows are (:meth:`compute_rows`)."""
        self.target = pin.SE3(pose)
        self._desired = None
        if velocity is None:
            self.target_velocity.fill(0.0)
        else:
            self.target_velocity[:] = velocity

    def set_offset(self, offset: np.ndarray) -> None:
        """Admittance offset ``Δx`` (world frame, m), added to the target translation."""
        self.offset[:] = offset
        self._desired = None

    def desired_pose(self, robot: RobotModel | None = None) -> pin.SE3:
        """``x^_d = x_d + Δx`` (world).  Without a target yet, the current pose
        (read from ``robot``) becomes the target."""
        if self._desired is None:
            if self.target is None:
                if robot is None:
                    raise RuntimeError("pose task has no target yet")
                self.target = pin.SE3(robot.data.oMf[self.frame_id])
            self._desired = pin.SE3(self.target.rotation, self.target.translation + self.offset)
        return self._desired

    def _inverse_relative(self, robot: RobotModel) -> pin.SE3:
        """``M^-1 = oMd^-1 oMe`` (the EE pose in the desired frame)."""
        return self.desired_pose(robot).actInv(robot.data.oMf[self.frame_id])

    def compute_error(self, robot: RobotModel, ctx: TickContext | None = None) -> np.ndarray:
        """``e_x = log6(oMe^-1 x^_d)`` (EE frame; m and rad)."""
        return -pin.log6(self._inverse_relative(robot)).vector

    def compute_jacobian(self, robot: RobotModel, ctx: TickContext | None = None) -> np.ndarray:
        """``Jlog6(M) Ad(M^-1) J_local = Jlog6(M^-1) J_local`` (6 x nv)."""
        J = pin.getFrameJacobian(robot.model, robot.data, self.frame_id, LOCAL)
        return pin.Jlog6(self._inverse_relative(robot)) @ J

    def compute_rows(self, robot: RobotModel, ctx: TickContext | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """(A17-A18): ``J q' = Jlog6(M) ν_d + K_e e_x``."""
        Md = self.desired_pose(robot)
        Mi = Md.actInv(robot.data.oMf[self.frame_id])          # M^-1 = oMd^-1 oMe
        A = pin.Jlog6(Mi) @ pin.getFrameJacobian(robot.model, robot.data, self.frame_id, LOCAL)
        b = self.gain * pin.log6(Mi).vector
        b *= -1.0                                               # e = log6(M) = -log6(M^-1)
        v = self.target_velocity
        if v.any():
            # ν_d: the target's body twist, world-aligned [v; ω] rotated into its frame
            Rt = Md.rotation.T
            b += pin.Jlog6(Mi.inverse()) @ np.concatenate([Rt @ v[:3], Rt @ v[3:]])
        return A, b
