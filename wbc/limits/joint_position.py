"""Joint position limits on the next configuration: ``q_min <= q + q' dt <= q_max``.

On the bounded 1-DOF joints (revolute, prismatic) only: a continuous joint
and a floating base have no range, their bounds are infinite (the robot's
``limits`` and :meth:`~wbc.robot.model.RobotModel.dof_positions`).
"""

from __future__ import annotations

import numpy as np

from wbc.limits.base import Limit
from wbc.robot.model import RobotModel
from wbc.tasks.base import TickContext


class JointPositionLimit(Limit):
    """``(q_min - q)/dt <= q' <= (q_max - q)/dt`` (rad/s), limits from the URDF.

    ``q`` is the configuration the command is integrated from: the measured
    joints, or the tick context's ``q_ref`` when the caller integrates from its
    previous command.  ``margin`` (rad) shrinks the range on both sides.
    Entries without a range (continuous joints, a floating base) are unbounded.
    """

    name = "joint_position"

    def __init__(self, robot: RobotModel, margin: float = 0.0) -> None:
        self.q_min = robot.limits.q_min + margin
        self.q_max = robot.limits.q_max - margin
        if np.any(self.q_min > self.q_max):
            raise ValueError(f"joint position margin {margin} rad empties a joint range")

        self._dt = None

    def box(self, robot: RobotModel, ctx: TickContext) -> tuple[np.ndarray, np.ndarray]:
        if ctx.dt != self._dt:
            self._dt = ctx.dt
            self._lo, self._hi = self.q_min / ctx.dt, self.q_max / ctx.dt
        q = robot.dof_positions(robot.q if ctx.q_ref is None else ctx.q_ref)
        qd = q / ctx.dt
        return self._lo - qd, self._hi - qd
