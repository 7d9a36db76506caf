"""Obstacle sources for the control loop.

:class:`TruthObstacles` reads the simulated world's exact robot-obstacle pairs.
It is **evaluation-grade ground truth**, the stand-in the transport issue uses
until perception (the depth camera pipeline) takes its place; a real robot has
no such source.  It is the only place the controller touches the simulator
beyond :class:`wbc.interface.RobotInterface`, and it says so in its name.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from wbc.robot.capsules import ClosestPair


class TruthObstacles:
    """Closest pairs from the world's ground truth (within ``max_distance``, m)."""

    def __init__(self, truth, max_distance: float = 0.5) -> None:
        self.truth = truth
        self.max_distance = float(max_distance)

    def pairs(self, t: float, q: np.ndarray) -> Sequence[ClosestPair]:
        return self.truth.closest_pairs(self.max_distance)
