"""One frame's pose in another: two hands on one box.

With ``T = oMr^-1 oMf`` the pose of ``frame`` in ``root`` and ``T_d`` its
target (in ``root``), the error is the SE(3) log in the frame's axes,
``e = log6(T^-1 T_d)`` (m, rad), and the rows are ``J q' = K e`` with the
exact Jacobian ``J = Jlog6(T_d^-1 T) (J_f - Ad(T^-1) J_r)``: ``J_f``, ``J_r``
the local (body) Jacobians of the two frames, ``J_f - Ad(T^-1) J_r`` the body
twist of ``T``.  Both frames move: on Baxter's two arms the task keeps the
hands' relative pose (the box held between them) and leaves where the box is
to the other tasks.  Rows 0-2 linear, 3-5 angular; ``mask`` and
``axis_weights`` as for the pose task.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
import pinocchio as pin

from wbc.config.task import MaskedTaskConfig
from wbc.errors import ConfigError
from wbc.robot.model import LOCAL, RobotModel
from wbc.tasks.base import Masked, Task, finite_input
from wbc.tasks.registry import register_task


class RelativePoseTaskConfig(MaskedTaskConfig):
    """``type: relative_pose``.  ``frame`` and ``root`` (two different frames);
    ``target_xyz`` (m) / ``target_rpy`` (rad): ``frame``'s target pose in
    ``root`` (neither given: their relative pose at the first tick; one given:
    the other is 0); ``gain`` (1/s, 1 or 6), ``mask`` (6 booleans),
    ``axis_weights`` (1 or 6, > 0)."""

    type: Literal["relative_pose"] = "relative_pose"
    frame: str
    root: str
    target_xyz: tuple[float, float, float] | None = None
    target_rpy: tuple[float, float, float] | None = None


@register_task("relative_pose", config=RelativePoseTaskConfig)
class RelativePoseTask(Masked, Task):
    """Pose of ``frame`` in ``root``; see the module docstring.

    Args:
        frame, root: two different frames of the robot.
        target: ``frame``'s target pose in ``root``; None: the one at the first tick.
        gain: ``K`` (1/s), scalar or 6 values.
        mask, axis_weights: see :class:`~wbc.tasks.base.Masked`.
    """

    size = 6

    def __init__(self, robot: RobotModel, frame: str, root: str, target: pin.SE3 | None = None,
                 gain: float | Sequence[float] = 5.0, mask: Sequence[bool] | None = None,
                 axis_weights: float | Sequence[float] = 1.0,
                 name: str = "relative_pose") -> None:
        self.name = name
        self.frame, self.root = frame, root
        self.frame_id = robot.frame_id(frame)
        self.root_id = robot.frame_id(root, field="root")
        if self.frame_id == self.root_id:
            raise ConfigError("a frame's pose relative to itself is constant: name two "
                              "different frames", field="root", value=root)
        self._init_rows(gain, mask, axis_weights)
        self._zero = np.zeros(6)
        #: ``frame``'s target pose in ``root``, or None: held at the first tick's
        self.target: pin.SE3 | None = None if target is None else pin.SE3(target)

    def set_target(self, pose: pin.SE3) -> None:
        """``frame``'s target pose in ``root``."""
        target = pin.SE3(pose)
        finite_input(self.name, "the target pose", target.homogeneous, (4, 4))
        self.target = target

    def relative_pose(self, robot: RobotModel) -> pin.SE3:
        """``T = oMr^-1 oMf`` at the last ``robot.update``."""
        return robot.data.oMf[self.root_id].actInv(robot.data.oMf[self.frame_id])

    def _parts(self, robot: RobotModel) -> tuple[pin.SE3, pin.SE3]:
        T = self.relative_pose(robot)
        if self.target is None:
            self.target = pin.SE3(T)
        return T, self.target.actInv(T)          # T, Mi = T_d^-1 T

    def _terms(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``e = log6(T^-1 T_d)`` (frame axes; m, rad), ``J = Jlog6(T_d^-1 T) (J_f -
        Ad(T^-1) J_r)``, no feed-forward."""
        T, Mi = self._parts(robot)
        Jf = pin.getFrameJacobian(robot.model, robot.data, self.frame_id, LOCAL)
        Jr = pin.getFrameJacobian(robot.model, robot.data, self.root_id, LOCAL)
        J = pin.Jlog6(Mi) @ (Jf - T.inverse().toActionMatrix() @ Jr)
        return -pin.log6(Mi).vector, J, self._zero

    @classmethod
    def from_config(cls, config: RelativePoseTaskConfig, robot: RobotModel) -> RelativePoseTask:
        target = None
        if config.target_xyz is not None or config.target_rpy is not None:
            R = pin.rpy.rpyToMatrix(*(config.target_rpy or (0.0, 0.0, 0.0)))
            target = pin.SE3(R, np.asarray(config.target_xyz or (0.0, 0.0, 0.0), float))
        return cls(robot, config.frame, config.root, target, gain=np.asarray(config.gain, float),
                   mask=config.mask, axis_weights=np.asarray(config.axis_weights, float))
