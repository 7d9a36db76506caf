"""Base class of hard constraints on the joint velocities ``q'`` (rad/s)."""

from __future__ import annotations

import numpy as np

from wbc.robot.model import RobotModel
from wbc.tasks.base import TickContext


class Limit:
    """A hard constraint.  Override :meth:`box` and/or :meth:`rows`."""

    name = "limit"

    def box(self, robot: RobotModel, ctx: TickContext) -> tuple[np.ndarray, np.ndarray] | None:
        """Bounds ``(lb, ub)`` on ``q'`` (rad/s), or None."""
        return None

    def rows(self, robot: RobotModel, ctx: TickContext
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Inequality rows ``(C, l, u)`` with ``l <= C q' <= u``, or None."""
        return None

    def command_sent(self, q_dot: np.ndarray) -> None:
        """The command ``q'`` (rad/s) the stack sent this tick (called by
        :meth:`wbc.stack.Stack.step`); limits with a memory (joint acceleration)
        keep it, the others ignore it."""
        return None
