"""The records a stage primitive hands out: its task, one tick's sample, a rollout.

:class:`StageTask` (the generalisation parameters of
:meth:`~wbc.learning.stage.StagePrimitive.reset`), :class:`StageSample` (the targets
of one control tick) and :class:`StageTrajectory` (a whole rollout).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

StageKind = Literal["move", "carry"]


@dataclass(frozen=True)
class StageTask:
    """Where and how a stage runs: the generalisation parameters.

    ``start``/``goal`` [m] world; ``duration`` [s] (= ``tau``); Move: ``start_orientation``
    and ``goal_orientation`` (unit quaternions, scalar last); Carry: ``orientation``
    (held constant, None if unknown) and ``force_start``/``force_goal`` [N].
    """

    start: NDArray[np.float64]
    goal: NDArray[np.float64]
    duration: float
    start_orientation: NDArray[np.float64] | None = None
    goal_orientation: NDArray[np.float64] | None = None
    orientation: NDArray[np.float64] | None = None
    force_start: float | None = None
    force_goal: float | None = None


@dataclass(slots=True)
class StageSample:
    """The targets of one control tick (world frame, SI units).

    ``t`` is wall-clock time since :meth:`StagePrimitive.reset` [s] (pauses included),
    ``progress`` the phase time over the duration (0 at start, 1 at the nominal end),
    ``phase`` the ``s`` of (A3), ``speed`` the time-scaling factor (1 running, 0
    paused).  ``quaternion`` is scalar-last; ``force*`` are None for a Move stage.
    Arrays are fresh per tick except the constant ones of a Carry stage (the held
    orientation and zero angular rates), which are read-only.
    """

    t: float
    progress: float
    phase: float
    speed: float
    finished: bool
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    quaternion: NDArray[np.float64] | None
    angular_velocity: NDArray[np.float64]
    angular_acceleration: NDArray[np.float64]
    force: float | None = None
    force_rate: float | None = None
    force_acceleration: float | None = None


@dataclass(frozen=True)
class StageTrajectory:
    """A whole rollout: arrays over ``t`` [s] (``(n,)``, ``(n, 3)``, ``(n, 4)``)."""

    t: NDArray[np.float64]
    progress: NDArray[np.float64]
    phase: NDArray[np.float64]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]
    quaternion: NDArray[np.float64] | None
    angular_velocity: NDArray[np.float64]
    angular_acceleration: NDArray[np.float64]
    force: NDArray[np.float64] | None = None
    force_rate: NDArray[np.float64] | None = None
    force_acceleration: NDArray[np.float64] | None = None
