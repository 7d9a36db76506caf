"""Centre of mass: ``J_c q' = K (c_d - c)`` (world, m), per-axis mask.

``c`` is the robot's centre of mass and ``J_c`` its Jacobian (3 x nv,
pinocchio's ``jacobianCenterOfMass``, over the controlled model: the locked
joints' bodies count at their locked pose).  A humanoid keeps its CoM over
the support polygon with ``mask: [true, true, false]`` (x, y; the height to
the lower levels).  The task keeps its own pinocchio data, so it leaves the
robot model's untouched.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar, Literal

import numpy as np
import pinocchio as pin

from wbc.config.task import MaskedTaskConfig
from wbc.robot.model import RobotModel
from wbc.tasks.base import MAX_ERROR, Masked, Task, check_max_error, finite_input
from wbc.tasks.registry import register_task


class ComTaskConfig(MaskedTaskConfig):
    """``type: com``.  ``target`` (world, m; default: the CoM at the first tick),
    ``gain`` (1/s, 1 or 3), ``mask`` (3 booleans), ``axis_weights`` (1 or 3)."""

    size: ClassVar[int] = 3

    type: Literal["com"] = "com"
    target: tuple[float, float, float] | None = None


@register_task("com", config=ComTaskConfig)
class ComTask(Masked, Task):
    """Centre-of-mass task; see the module docstring.

    Args:
        target: target CoM (world, m); None: the CoM at the first tick.
        gain: ``K`` (1/s), scalar or 3 values.
        mask, axis_weights: see :class:`~wbc.tasks.base.Masked`.
        max_error: the error's saturation (m, :func:`wbc.tasks.base.saturate`).
    """

    size = 3

    def __init__(self, robot: RobotModel, target: Sequence[float] | None = None,
                 gain: float | Sequence[float] = 5.0, mask: Sequence[bool] | None = None,
                 axis_weights: float | Sequence[float] = 1.0, name: str = "com",
                 max_error: float = MAX_ERROR) -> None:
        self.name = name
        self._init_rows(gain, mask, axis_weights)
        self.max_error = check_max_error(max_error)
        self._data = robot.model.createData()
        #: target CoM (world, m), or None: held at the first tick's
        self.target: np.ndarray | None = None if target is None else np.asarray(target, float)
        self._q: np.ndarray | None = None
        self._J = np.zeros((3, robot.nv))
        self._zero = np.zeros(3)

    def set_target(self, com: Sequence[float]) -> None:
        """Target CoM (world, m)."""
        self.target = finite_input(self.name, "the target CoM", com, (3,))

    def _update(self, robot: RobotModel) -> None:
        q = robot.q
        if self._q is None or not np.array_equal(self._q, q):   # once per tick
            self._J = pin.jacobianCenterOfMass(robot.model, self._data, q, False)
            self._q = q.copy()

    def current(self, robot: RobotModel) -> np.ndarray:
        """The CoM (world, m) at the last ``robot.update``."""
        self._update(robot)
        return self._data.com[0].copy()

    def _terms(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``e = c_d - c`` (world, m), ``J = J_c``, no feed-forward."""
        c = self.current(robot)
        if self.target is None:
            self.target = c.copy()
        return self.target - c, self._J, self._zero
