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


class PaddedObstacles:
    """Another source's pairs with every distance shrunk by ``pad`` (m), the
    obstacle point moved by ``pad`` towards the robot along the pair's normal.

    For a one-view depth camera (:mod:`wbc.perception`): it sees the side of an
    obstacle that faces it, and when that side faces away from the arm, ``L`` is
    measured to the visible surface and is too large by up to the obstacle's
    depth (``docs/perception.md``, "One view").  Padding by the depth of the
    obstacles one expects (a forearm: 6-9 cm) makes the repulsion and β act on a
    distance that is not larger than the true one.  ``speed_scale`` and
    ``state`` are those of the wrapped source.
    """

    def __init__(self, source, pad: float) -> None:
        if not pad >= 0:
            raise ValueError(f"pad must be >= 0 m, got {pad}")
        self.source = source
        self.pad = float(pad)

    @property
    def speed_scale(self) -> float:
        return float(getattr(self.source, "speed_scale", 1.0))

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
