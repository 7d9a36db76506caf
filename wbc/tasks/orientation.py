"""Orientation of a frame: 3 rows, the position left free.

``J q' = ff + K e`` with, in the frame's own axes (default),
``e = log3(R^T R_d)`` and ``J = Jlog3(E^T) R^T J_ω`` (``E = R^T R_d``), or in
world-aligned axes (``axes="world"``) ``e = log3(R_d R^T)`` and
``J = Jlog3(E) J_ω`` (``E = R_d R^T``): exact derivatives of the SO(3) log
(:mod:`wbc.tasks.frames`), rad.  ``mask`` removes axes: e.g. keep a tool
upright (local z aligned) and leave the rotation about it free.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated, Literal

import numpy as np
import pinocchio as pin
from pydantic import Field, field_validator

from wbc.config.task import NonNegative, TaskConfig, check_mask, check_vector
from wbc.robot.model import RobotModel
from wbc.tasks.base import Masked, Task, TickContext
from wbc.tasks.frames import Axes, orientation_terms
from wbc.tasks.registry import register_task


class OrientationTaskConfig(TaskConfig):
    """``type: orientation``.  ``frame`` (default the robot's ``ee_frame``),
    ``target_rpy`` (world, rad, roll-pitch-yaw; default: the frame's
    orientation at the first tick), ``gain`` (1/s, 1 or 3), ``axes``
    (``local``/``world``), ``mask`` (3 booleans), ``axis_weights``."""

    type: Literal["orientation"] = "orientation"
    frame: str | None = None
    target_rpy: tuple[float, float, float] | None = None
    gain: NonNegative | list[NonNegative] = 5.0
    axes: Literal["local", "world"] = "local"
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


@register_task("orientation", config=OrientationTaskConfig)
class OrientationTask(Masked, Task):
    """Frame orientation task; see the module docstring.

    Args:
        frame: a frame name (default the robot's ``ee_frame``).
        target: target rotation (world, 3 x 3); None: the frame's at the first tick.
        gain: ``K`` (1/s), scalar or 3 values.
        axes: ``"local"`` (default) or ``"world"``.
        mask, axis_weights: see :class:`~wbc.tasks.base.Masked`.
    """

    size = 3

    def __init__(self, robot: RobotModel, frame: str | None = None,
                 target: np.ndarray | None = None, gain: float | Sequence[float] = 5.0,
                 axes: Axes = "local", mask: Sequence[bool] | None = None,
                 axis_weights: float | Sequence[float] = 1.0, name: str = "orientation") -> None:
        if axes not in ("local", "world"):
            raise ValueError(f"axes must be 'local' or 'world', got {axes!r}")
        if frame is None:
            if robot.config.ee_frame is None:
                raise ValueError("no frame given and the robot names no ee_frame")
            frame = robot.config.ee_frame
        self.name = name
        self.frame = frame
        self.frame_id = robot.frame_id(frame)
        self.axes = axes
        self._init_rows(gain, mask, axis_weights)
        #: target rotation (world), or None: held at the frame's at the first tick
        self.target: np.ndarray | None = None if target is None else np.array(target, float)
        #: target angular velocity (world-aligned, rad/s)
        self.target_velocity = np.zeros(3)

    def set_target(self, rotation: np.ndarray, velocity: Sequence[float] | None = None) -> None:
        """Target rotation (world, 3 x 3) and angular velocity (world, rad/s)."""
        self.target = np.array(rotation, dtype=float)
        self.target_velocity[:] = 0.0 if velocity is None else velocity

    def _terms(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self.target is None:
            self.target = robot.data.oMf[self.frame_id].rotation.copy()
        return orientation_terms(robot, self.frame_id, self.target, self.target_velocity,
                                 self.axes)

    def compute_error(self, robot: RobotModel, ctx: TickContext | None = None) -> np.ndarray:
        """``log3(R^T R_d)`` (local) or ``log3(R_d R^T)`` (world), rad, kept rows."""
        return self._select_vec(self._terms(robot)[0])

    def compute_jacobian(self, robot: RobotModel, ctx: TickContext | None = None) -> np.ndarray:
        J = self._terms(robot)[1]
        return J if self.rows is None else J[self.rows]

    def compute_rows(self, robot: RobotModel, ctx: TickContext | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """``J q' = ff + K e`` (kept rows)."""
        e, J, ff = self._terms(robot)
        return self._select(J, ff + self.gain * e)

    @classmethod
    def from_config(cls, config: OrientationTaskConfig, robot: RobotModel) -> OrientationTask:
        R = None if config.target_rpy is None else pin.rpy.rpyToMatrix(*config.target_rpy)
        return cls(robot, config.frame, R, gain=np.asarray(config.gain, float), axes=config.axes,
                   mask=config.mask, axis_weights=np.asarray(config.axis_weights, float))
