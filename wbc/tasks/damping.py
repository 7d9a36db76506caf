"""Damping: ``S q' = 0``, the joint velocities as small as the levels above allow.

A regularisation task (mink's and pink's damping task): on a low level, or
with a small weight beside other tasks, it settles the directions no other
task fixes at rest rather than leaving them to ``ε``.  Its error is 0 (no
target) and its Jacobian the selection ``S`` of the joints' velocities (all
of them by default; a free-flyer's 6 too when listed).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from wbc.config.task import TaskConfig, unique_names
from wbc.robot.model import RobotModel
from wbc.tasks.base import Task, TickContext, joint_infos, selection
from wbc.tasks.registry import register_task


class DampingTaskConfig(TaskConfig):
    """``type: damping``.  ``joints``: default every controlled joint."""

    type: Literal["damping"] = "damping"
    joints: list[str] | None = Field(default=None, min_length=1)

    _unique = field_validator("joints")(unique_names)


@register_task("damping", config=DampingTaskConfig)
class DampingTask(Task):
    """``S q' = 0`` on the given joints (default all); see the module docstring."""

    def __init__(self, robot: RobotModel, joints: Sequence[str] | None = None,
                 name: str = "damping") -> None:
        self.name = name
        names = list(joints) if joints is not None else list(robot.joint_names)
        self.joints = names
        info = joint_infos(robot, names)
        self.index = np.array([i.idx_v + k for i in info for k in range(i.nv)], dtype=int)
        self._S = selection(self.index, robot.nv)
        self._zero = np.zeros(len(self.index))
        self.gram = self._S.T @ self._S

    def compute_error(self, robot: RobotModel, ctx: TickContext | None = None) -> np.ndarray:
        """No target: 0 (as many entries as velocities)."""
        return self._zero.copy()

    def compute_jacobian(self, robot: RobotModel, ctx: TickContext | None = None) -> np.ndarray:
        """``S``, the selection of the joints' velocities."""
        return self._S
