"""Joint velocity limits ``|q'| <= scale * v_max`` (rad/s)."""

from __future__ import annotations

import numpy as np

from wbc.limits.base import Limit
from wbc.robot.model import RobotModel
from wbc.tasks.base import TickContext


class JointVelocityLimit(Limit):
    """``-scale v_max <= q' <= scale v_max``, ``v_max`` from the URDF or the robot YAML."""

    name = "joint_velocity"

    def __init__(self, robot: RobotModel, scale: float = 1.0) -> None:
        if not 0.0 < scale <= 1.0:
            raise ValueError(f"velocity limit scale must be in (0, 1], got {scale}")
        self.v_max = scale * robot.limits.v_max
        self._lb = -self.v_max.copy()

    def box(self, robot: RobotModel, ctx: TickContext) -> tuple[np.ndarray, np.ndarray]:
        return self._lb, self.v_max
