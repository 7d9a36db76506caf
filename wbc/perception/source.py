"""Perception as the transport loop's obstacle source (NOTES.md sections 3-5).

:class:`PerceptionSource` implements the ``ObstacleSource`` protocol of
:mod:`wbc.transport.loop` (``pairs(t, q) -> Sequence[ClosestPair]``) from what a
real robot gives: the latest depth frame of a
:class:`wbc.interface.RobotInterface` and the measured joint positions.  Each
call is one :meth:`ObstacleTracker.tick <wbc.perception.tracker.ObstacleTracker.tick>`;
the tick's :class:`~wbc.perception.tracker.ObstacleState` stays in
:attr:`PerceptionSource.state` for the loop to apply the staleness policy: scale
its trajectory's time rate and commanded speed by ``state.speed_scale`` and hold
still while ``state.must_stop`` (no frame yet, or the camera silent for
``timing.stop_timeout``).

Example::

    robot_model = load_robot("robots/baxter.yaml")
    source = PerceptionSource.from_config(world.robot, robot_model, "tasks/perception.yaml")
    controller = CarryController(..., obstacles=source)
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from wbc.interface import RobotInterface
from wbc.perception.config import PerceptionConfig
from wbc.perception.pipeline import Perception
from wbc.perception.tracker import ObstacleState, ObstacleTracker
from wbc.robot.capsules import ClosestPair
from wbc.robot.model import RobotModel


class PerceptionSource:
    """Closest pairs from the robot's depth camera (module docstring)."""

    def __init__(self, robot: RobotInterface, perception: Perception) -> None:
        self.robot = robot
        self.perception = perception
        self.tracker = ObstacleTracker(perception)
        self.state: ObstacleState | None = None
        self.timings: list[dict[str, float]] = []      #: per processed frame (ms)

    @classmethod
    def from_config(cls, robot: RobotInterface, model: RobotModel,
                    config: PerceptionConfig | str | Path | dict | None = None
                    ) -> PerceptionSource:
        return cls(robot, Perception(model, config))

    def pairs(self, t: float, q: np.ndarray) -> Sequence[ClosestPair]:
        """Closest pairs (world, m) at time ``t`` (s) for joint positions ``q`` (rad)."""
        self.state = self.tracker.tick(t, q, self.robot.depth_frame())
        if self.state.new_frame and self.state.result is not None:
            self.timings.append(self.state.result.timings)
        return self.state.pairs

    @property
    def speed_scale(self) -> float:
        """Factor in [0, 1] for the trajectory's time rate and the commanded speed
        (0 before the first call: do not move blind)."""
        return 0.0 if self.state is None else self.state.speed_scale
