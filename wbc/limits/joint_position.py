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
    previous command.  ``margin`` (rad) shrinks the range on both sides: the
    commands stay that far inside it, so that a servo's overshoot keeps the
    *measured* joints inside it too (tasks/carry.yaml).  A joint that is already
    in the margin's band (inside the URDF range, outside the shrunk one) is not
    sent back in one tick, which could take a jump of ``margin / dt`` rad/s past
    an acceleration limit: it may stay or move inwards at any speed, not outwards
    (``max((q_min - q)/dt, min((q_min + margin - q)/dt, 0))`` below, likewise
    above); beyond the URDF range the plain bound brings it back.
    Entries without a range (continuous joints, a floating base) are unbounded.
    """

    name = "joint_position"

    def __init__(self, robot: RobotModel, margin: float = 0.0) -> None:
        #: the URDF range (rad)
        self.q_min_hard = robot.limits.q_min.copy()
        self.q_max_hard = robot.limits.q_max.copy()
        self.margin = float(margin)
        #: the range the commands keep to (rad): the URDF's shrunk by ``margin``
        self.q_min = robot.limits.q_min + margin
        self.q_max = robot.limits.q_max - margin
        if np.any(self.q_min > self.q_max):
            raise ValueError(f"joint position margin {margin} rad empties a joint range")

        self._dt = None

    def box(self, robot: RobotModel, ctx: TickContext) -> tuple[np.ndarray, np.ndarray]:
        if ctx.dt != self._dt:
            self._dt = ctx.dt
            self._lo, self._hi = self.q_min / ctx.dt, self.q_max / ctx.dt
            self._lo_h, self._hi_h = self.q_min_hard / ctx.dt, self.q_max_hard / ctx.dt
        q = robot.dof_positions(robot.q if ctx.q_ref is None else ctx.q_ref)
        qd = q / ctx.dt
        lo, hi = self._lo - qd, self._hi - qd
        if self.margin > 0.0:      # in the margin's band: stay or go inwards (docstring)
            lo = np.maximum(self._lo_h - qd, np.minimum(lo, 0.0))
            hi = np.minimum(self._hi_h - qd, np.maximum(hi, 0.0))
        return lo, hi
