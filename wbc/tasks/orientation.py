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
from typing import ClassVar, Literal

import numpy as np
import pinocchio as pin

from wbc.config.task import MaskedTaskConfig
from wbc.robot.model import RobotModel
from wbc.tasks.base import Masked, Task, finite_input
from wbc.tasks.frames import Axes, orientation_terms
from wbc.tasks.registry import register_task


class OrientationTaskConfig(MaskedTaskConfig):
    """``type: orientation``.  ``frame`` (default the robot's ``ee_frame``),
    ``target_rpy`` (world, rad, roll-pitch-yaw; default: the frame's
    orientation at the first tick), ``gain`` (1/s, 1 or 3), ``axes``
    (``local``/``world``), ``mask`` (3 booleans), ``axis_weights``."""

    size: ClassVar[int] = 3

    type: Literal["orientation"] = "orientation"
    frame: str | None = None
    target_rpy: tuple[float, float, float] | None = None
    axes: Literal["local", "world"] = "local"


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
    linear = None    # (an angle error is at most pi rad: nothing to saturate)

    def __init__(self, robot: RobotModel, frame: str | None = None,
                 target: np.ndarray | None = None, gain: float | Sequence[float] = 5.0,
                 axes: Axes = "local", mask: Sequence[bool] | None = None,
                 axis_weights: float | Sequence[float] = 1.0, name: str = "orientation") -> None:
        self.name = name
        self._init_frame(robot, frame, axes)
        self._init_rows(gain, mask, axis_weights)
        #: target rotation (world), or None: held at the frame's at the first tick
        self.target: np.ndarray | None = None if target is None else np.array(target, float)
        #: target angular velocity (world-aligned, rad/s)
        self.target_velocity = np.zeros(3)

    def set_target(self, rotation: np.ndarray, velocity: Sequence[float] | None = None) -> None:
        """Target rotation (world, 3 x 3) and angular velocity (world, rad/s)."""
        target = finite_input(self.name, "the target rotation", rotation, (3, 3))
        if velocity is not None:
            velocity = finite_input(self.name, "the target angular velocity", velocity, (3,))
        self.target = target
        self.target_velocity[:] = 0.0 if velocity is None else velocity

    def _terms(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``e = log3(R^T R_d)`` (local) or ``log3(R_d R^T)`` (world), rad; their
        exact Jacobians and feed-forward (:mod:`wbc.tasks.frames`)."""
        if self.target is None:
            self.target = robot.data.oMf[self.frame_id].rotation.copy()
        return orientation_terms(robot, self.frame_id, self.target, self.target_velocity,
                                 self.axes)

    @classmethod
    def from_config(cls, config: OrientationTaskConfig, robot: RobotModel) -> OrientationTask:
        R = None if config.target_rpy is None else pin.rpy.rpyToMatrix(*config.target_rpy)
        return cls(robot, config.frame, R, gain=np.asarray(config.gain, float), axes=config.axes,
                   mask=config.mask, axis_weights=np.asarray(config.axis_weights, float))
