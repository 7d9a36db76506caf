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

from wbc.interface import ObstacleSource
from wbc.robot.capsules import ClosestPair


class TruthObstacles:
    """Closest pairs from the world's ground truth (within ``max_distance``, m);
    never stale (``speed_scale`` 1)."""

    speed_scale = 1.0

    def __init__(self, truth, max_distance: float = 0.5) -> None:
        self.truth = truth
        self.max_distance = float(max_distance)

    def pairs(self, t: float, q: np.ndarray) -> Sequence[ClosestPair]:
        return self.truth.closest_pairs(self.max_distance)


class PaddedObstacles:
    """Another source's pairs with every distance shrunk by ``pad`` (m), the
    obstacle point moved by ``pad`` towards the robot along the pair's normal.

    A blanket margin, for experiments.  The one-view problem it was made for (a
    depth camera sees the side of an obstacle that faces it, so ``L`` to the
    visible surface is too large by up to the obstacle's depth when its arm-side
    is hidden) is now handled inside the perception pipeline, per obstacle: a
    capsule or sphere fitted behind each cluster along the camera's rays
    (:mod:`wbc.perception.shape`, ``shape.pad`` for a margin) and a
    constant-velocity tracker between frames (:mod:`wbc.perception.motion`).
    A blanket pad of 7 cm restored the distance but, added to the raw 30 Hz
    distances, made the avoidance jerky (10-18 N force errors; docs/perception.md).
    ``speed_scale`` and ``state`` are those of the wrapped source.
    """

    def __init__(self, source: ObstacleSource, pad: float) -> None:
        if not pad >= 0:
            raise ValueError(f"pad must be >= 0 m, got {pad}")
        self.source = source
        self.pad = float(pad)

    @property
    def speed_scale(self) -> float:
        return float(self.source.speed_scale)

    @property
    def state(self):
        return getattr(self.source, "state", None)

    def pairs(self, t: float, q: np.ndarray) -> Sequence[ClosestPair]:
        out = []
        for p in self.source.pairs(t, q):
            out.append(ClosestPair(p.link, p.frame_id, p.p_robot,
                                   np.asarray(p.p_obstacle) + self.pad * np.asarray(p.normal),
                                   p.distance - self.pad, p.normal))
        return out
