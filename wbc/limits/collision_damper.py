"""Velocity damper: the inequality form of the repulsion (NOTES §3, beyond the paper).

For each closest pair with ``L < L_i`` (influence distance, m), the distance may
shrink no faster than ``ξ (L - L_s)/(L_i - L_s)`` (m/s), ``L_s`` the security
distance:  ``n^T J_o q' >= -ξ (L - L_s)/(L_i - L_s)``, with ``n`` the unit vector
from the obstacle to the robot point and ``J_o`` that point's 3 x nv Jacobian
(world frame).  It acts only when needed, unlike the repulsion task.
"""

from __future__ import annotations

import numpy as np

from wbc.limits.base import Limit
from wbc.robot.model import RobotModel
from wbc.tasks.base import TickContext


class CollisionDamper(Limit):
    """``n^T J_o q' >= -ξ (L - L_s)/(L_i - L_s)`` for every pair with ``L < L_i``."""

    name = "collision_damper"

    def __init__(self, L_influence: float = 0.25, L_security: float = 0.05,
                 xi: float = 0.5) -> None:
        if not 0.0 <= L_security < L_influence:
            raise ValueError(f"need 0 <= L_security < L_influence, got {L_security}, {L_influence}")
        if not xi > 0:
            raise ValueError(f"xi must be > 0 m/s, got {xi}")
        self.L_i, self.L_s, self.xi = float(L_influence), float(L_security), float(xi)

    def rows(self, robot: RobotModel, ctx: TickContext
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        pairs = [p for p in ctx.pairs if p.distance < self.L_i]
        if not pairs:
            return None
        C = np.vstack([p.normal @ robot.point_jacobian(p.frame_id, p.p_robot) for p in pairs])
        L = np.array([p.distance for p in pairs])
        lower = -self.xi * (L - self.L_s) / (self.L_i - self.L_s)
        return C, lower, np.full(len(pairs), np.inf)
