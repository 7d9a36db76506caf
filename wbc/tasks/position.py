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
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, field_validator

from wbc.config.task import NonNegative, TaskConfig, check_mask, check_vector
from wbc.robot.model import RobotModel
from wbc.tasks.base import Masked, Task, TickContext
from wbc.tasks.frames import Axes, position_terms
from wbc.tasks.registry import register_task


class PositionTaskConfig(TaskConfig):
    """``type: position``.  ``frame`` (default the robot's ``ee_frame``), ``point``
    in it (m), ``target`` (world, m; default: where the point is at the first
    tick), ``gain`` (1/s, 1 or 3 values), ``axes`` (``world``/``local``),
    ``mask`` (3 booleans), ``axis_weights`` (1 or 3, > 0)."""

    type: Literal["position"] = "position"
    frame: str | None = None
    point: tuple[float, float, float] | None = None
    target: tuple[float, float, float] | None = None
    gain: NonNegative | list[NonNegative] = 5.0
    axes: Literal["world", "local"] = "world"
    mask: list[bool] | None = None
    axis_weights: Annotated[float, Field(gt=0.0)] | list[Annotated[float, Field(gt=0.0)]] = 1.0

    @field_validator("gain", "axis_weights")
    @classmethod
    def _three(cls, v: float | list[float]) -> float | list[float]:
        return check_vector(v, (3,), "this key")

    @field_validator("mask")
    @classmethod
    def _mask(cls, v: list[bool] | None) -> list[bool] | None:
        return check_mask(v, 3)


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
                 axis_weights: float | Sequence[float] = 1.0, name: str = "position") -> None:
        if axes not in ("local", "world"):
            raise ValueError(f"axes must be 'local' or 'world', got {axes!r}")
        if frame is None:
            if robot.config.ee_frame is None:
                raise ValueError("no frame given and the robot names no ee_frame")
            frame = robot.config.ee_frame
        self.name = name
        self.frame = frame
        self.frame_id = robot.frame_id(frame)
        self.point = None if point is None else np.asarray(point, dtype=float)
        self.axes = axes
        self._init_rows(gain, mask, axis_weights)
        #: target position (world, m), or None: held where the point is at the first tick
        self.target: np.ndarray | None = None if target is None else np.asarray(target, float)
        #: target velocity (world, m/s)
        self.target_velocity = np.zeros(3)

    def set_target(self, position: Sequence[float], velocity: Sequence[float] | None = None
                   ) -> None:
        """Target position (world, m) and its velocity (m/s, default 0)."""
        self.target = np.array(position, dtype=float)
        self.target_velocity[:] = 0.0 if velocity is None else velocity

    def current(self, robot: RobotModel) -> np.ndarray:
        """The point's world position (m) at the last ``robot.update``."""
        M = robot.data.oMf[self.frame_id]
        return M.translation.copy() if self.point is None else M.act(self.point)

    def _terms(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self.target is None:
            self.target = self.current(robot)
        return position_terms(robot, self.frame_id, self.point, self.target,
                              self.target_velocity, self.axes)

    def compute_error(self, robot: RobotModel, ctx: TickContext | None = None) -> np.ndarray:
        """``p_d - p`` (world axes) or ``R^T (p_d - p)`` (local), m, kept rows."""
        return self._select_vec(self._terms(robot)[0])

    def compute_jacobian(self, robot: RobotModel, ctx: TickContext | None = None) -> np.ndarray:
        """``J_p`` (world) or ``R^T J_p - [e]x R^T J_ω`` (local), kept rows x nv."""
        J = self._terms(robot)[1]
        return J if self.rows is None else J[self.rows]

    def compute_rows(self, robot: RobotModel, ctx: TickContext | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """``J q' = v_d + K e`` (kept rows)."""
        e, J, ff = self._terms(robot)
        return self._select(J, ff + self.gain * e)
