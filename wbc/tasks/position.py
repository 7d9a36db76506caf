"""Position of a point of a frame: 3 rows, the orientation left free.

``J_p q' = v_d + K (p_d - p)`` in world-aligned axes (default), with ``p``
the point (``point``, m, in the frame; default its origin) and ``J_p`` its
world Jacobian; in the frame's own axes (``axes="local"``)
``e = R^T (p_d - p)``, ``J = R^T J_p - [e]x R^T J_ω`` (exact: the axes turn
with the frame; :mod:`wbc.tasks.frames`).  ``mask`` removes axes (e.g.
``[true, true, false]``: x and y only, the height to the lower levels).

Under a position-only EE task a 7-DOF arm keeps four free directions, so the
repulsion task below gets its 3-D form (A19) where ``J_o Z`` has rank 3.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar, Literal

import numpy as np

from wbc.config.task import MaskedTaskConfig
from wbc.robot.model import RobotModel
from wbc.tasks.base import MAX_ERROR, Masked, Task, check_max_error, finite_input
from wbc.tasks.frames import Axes, position_terms
from wbc.tasks.registry import register_task

#: PositionTask.set_target's store in C++ (installed by :mod:`wbc.native` when
#: its extension is built): ``f(task, position, velocity)`` stores a float64
#: position of 3 and a velocity of None or a float64 array of 3, all finite,
#: exactly as the Python code below, and returns True; anything else False,
#: nothing stored (the Python code then runs).  ~0.3 µs against ~1.6.
_compiled_set_target = None


class PositionTaskConfig(MaskedTaskConfig):
    """``type: position``.  ``frame`` (default the robot's ``ee_frame``), ``point``
    in it (m), ``target`` (world, m; default: where the point is at the first
    tick), ``gain`` (1/s, 1 or 3 values), ``axes`` (``world``/``local``),
    ``mask`` (3 booleans), ``axis_weights`` (1 or 3, > 0)."""

    size: ClassVar[int] = 3

    type: Literal["position"] = "position"
    frame: str | None = None
    point: tuple[float, float, float] | None = None
    target: tuple[float, float, float] | None = None
    axes: Literal["world", "local"] = "world"


@register_task("position", config=PositionTaskConfig)
class PositionTask(Masked, Task):
    """Point position task; see the module docstring.

    Args:
        frame: a frame name (default the robot's ``ee_frame``).
        point: the point in the frame (m), default its origin.
        target: target position (world, m); None: the point's position at the
            first tick.
        gain: ``K`` (1/s), scalar or 3 values.
        axes: ``"world"`` (default) or ``"local"`` (the frame's axes).
        mask, axis_weights: see :class:`~wbc.tasks.base.Masked`.
    """

    size = 3

    def __init__(self, robot: RobotModel, frame: str | None = None,
                 point: Sequence[float] | None = None, target: Sequence[float] | None = None,
                 gain: float | Sequence[float] = 5.0, axes: Axes = "world",
                 mask: Sequence[bool] | None = None,
                 axis_weights: float | Sequence[float] = 1.0, name: str = "position",
                 max_error: float = MAX_ERROR) -> None:
        self.name = name
        self.max_error = check_max_error(max_error)
        self._init_frame(robot, frame, axes)
        self.point = None if point is None else np.asarray(point, dtype=float)
        self._init_rows(gain, mask, axis_weights)
        #: target position (world, m), or None: held where the point is at the first tick
        self.target: np.ndarray | None = None if target is None else np.asarray(target, float)
        #: target velocity (world, m/s)
        self.target_velocity = np.zeros(3)

    def set_target(self, position: Sequence[float], velocity: Sequence[float] | None = None
                   ) -> None:
        """Target position (world, m) and its velocity (m/s, default 0)."""
        if _compiled_set_target is not None and _compiled_set_target(self, position, velocity):
            return
        target = finite_input(self.name, "the target position", position, (3,))
        if velocity is not None:
            velocity = finite_input(self.name, "the target velocity", velocity, (3,))
        self.target = target
        self.target_velocity[:] = 0.0 if velocity is None else velocity

    def current(self, robot: RobotModel) -> np.ndarray:
        """The point's world position (m) at the last ``robot.update``."""
        M = robot.data.oMf[self.frame_id]
        return M.translation.copy() if self.point is None else M.act(self.point)

    def _terms(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``e = p_d - p`` (world axes) or ``R^T (p_d - p)`` (local), m; ``J = J_p``
        or ``R^T J_p - [e]x R^T J_ω``; ``ff`` the target's velocity in those axes."""
        if self.target is None:
            self.target = self.current(robot)
        return position_terms(robot, self.frame_id, self.point, self.target,
                              self.target_velocity, self.axes)
