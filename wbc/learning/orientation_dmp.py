"""A Cartesian orientation DMP on unit quaternions, usable on its own.

The orientation path ``q(t)`` (scalar-last, world frame) is written in the log-map
chart about its start, ``r(t) = Log(q_0^-1 ⊗ q(t))`` (:mod:`wbc.learning.orientation`),
and ``r`` is learned by a 3-D :class:`~wbc.learning.dmp.DMP` (A4-A10).  Whatever the
DMP produces, ``q = q_0 ⊗ Exp(r)`` is a unit quaternion, so the path never leaves
SO(3) (the Move stage plans its orientation the same way).  A new start orientation
moves the chart with it (the learned rotation is kept relative to the start); a new
goal orientation is reached exactly.  The chart covers rotations below 162 degrees
from the start (checked when fitting and configuring).

Rates: world angular velocity ``R(q) J_r(r) dr/dt`` [rad/s] and acceleration
``R(q) (J_r r'' + dJ_r/dt r')`` [rad/s²] (:class:`~wbc.learning.orientation.OrientationChart`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc.learning import orientation as so3
from wbc.learning.dmp import DMP
from wbc.learning.stepper import PhaseStepper

#: largest rotation from the chart's origin (the start) an orientation DMP accepts
MAX_ANGLE = 0.9 * math.pi


@dataclass(frozen=True)
class OrientationTrajectory:
    """A rollout: ``quaternion`` (n, 4) scalar-last, ``angular_velocity`` and
    ``angular_acceleration`` (n, 3) in the world frame, at ``t`` [s]."""

    t: NDArray[np.float64]
    quaternion: NDArray[np.float64]
    angular_velocity: NDArray[np.float64]
    angular_acceleration: NDArray[np.float64]


class OrientationDMP:
    """An orientation DMP: ``fit(t, q)``, ``configure(start=, goal=, tau=)``, ``rollout``,
    ``step`` (one control tick); ``**dmp_options`` go to the chart's 3-D
    :class:`~wbc.learning.dmp.DMP` (gains, basis, approximator, ...)."""

    def __init__(self, **dmp_options: Any) -> None:
        self.dmp = DMP(3, names=("rx", "ry", "rz"), **dmp_options)
        self._chart = so3.OrientationChart([0.0, 0.0, 0.0, 1.0])
        self._goal = np.array([0.0, 0.0, 0.0, 1.0])
        self._stepper: PhaseStepper | None = None

    def _chart_of(self, q: NDArray[np.float64], what: str) -> NDArray[np.float64]:
        r = self._chart.to_chart(q)
        worst = float(np.max(np.linalg.norm(np.atleast_2d(r), axis=1)))
        if worst > MAX_ANGLE:
            raise ValueError(f"{what} is {math.degrees(worst):.0f} deg from the start; the "
                             f"log-map chart needs < {math.degrees(MAX_ANGLE):.0f} deg")
        return r

    def fit(self, t: ArrayLike, q: ArrayLike, **fit_options: Any) -> OrientationDMP:
        """Learn from a quaternion path ``q`` (n, 4) (scalar-last, signs made continuous)
        sampled at ``t`` [s]; ``fit_options`` as :meth:`DMP.fit` (method, tail, ...)."""
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or q.shape[1] != 4 or not np.all(np.isfinite(q)) \
                or np.any(np.linalg.norm(q, axis=1) == 0.0):
            raise ValueError(f"q must be (n, 4) finite non-zero quaternions, got {q.shape}")
        q = so3.make_continuous(so3.normalize(q))
        self._chart = so3.OrientationChart(q[0])
        r = self._chart_of(q, "the orientation path")
        self.dmp.fit(t, r, **fit_options)
        self._goal = so3.normalize(q[-1])
        self._stepper = None
        return self

    @property
    def start(self) -> NDArray[np.float64]:
        """The start orientation (unit quaternion, scalar-last)."""
        return self._chart.origin.copy()

    @property
    def goal(self) -> NDArray[np.float64]:
        """The goal orientation (unit quaternion, scalar-last)."""
        return self._goal.copy()

    @property
    def tau(self) -> float:
        return self.dmp.tau

    def configure(self, *, start: ArrayLike | None = None, goal: ArrayLike | None = None,
                  tau: float | None = None) -> OrientationDMP:
        """A new start and/or goal orientation (quaternions) and/or duration [s]."""
        if start is not None:
            self._chart = so3.OrientationChart(np.asarray(start, dtype=float))
        if goal is not None:
            g = np.asarray(goal, dtype=float)
            if g.shape != (4,) or not np.all(np.isfinite(g)) or np.linalg.norm(g) == 0.0:
                raise ValueError(f"goal must be a quaternion (x, y, z, w), got {goal!r}")
            self._goal = so3.normalize(g)
        self.dmp.configure(start=np.zeros(3), goal=self._chart_of(self._goal, "the goal"),
                           tau=tau)
        self._stepper = None
        return self

    def rollout(self, dt: float = 0.01, t_end: float | None = None) -> OrientationTrajectory:
        """The whole orientation trajectory from the current start and goal."""
        r = self.dmp.rollout(dt, t_end)
        q, w, wd = self._chart.world_rates(r.y, r.yd, r.ydd)
        return OrientationTrajectory(r.t, q, w, wd)

    def reset(self) -> None:
        """Restart :meth:`step` at ``t = 0`` with the current start, goal and duration."""
        self._stepper = PhaseStepper([self.dmp])

    def step(self, dt: float) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                       NDArray[np.float64]]:
        """One control tick: quaternion, world angular velocity and acceleration."""
        if self._stepper is None:
            self.reset()
        assert self._stepper is not None
        st = self._stepper
        st.advance(dt)
        q, w, wd = self._chart.world_rates_scalar(st.y, st.yd, st.ydd)
        return np.array(q), np.array(w), np.array(wd)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form: the chart's DMP and the start and goal orientations."""
        return {"dmp": self.dmp.to_dict(), "start": self.start.tolist(),
                "goal": self.goal.tolist()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> OrientationDMP:
        out = cls.__new__(cls)
        out.dmp = DMP.from_dict(data["dmp"])
        out._chart = so3.OrientationChart(np.asarray(data["start"], dtype=float))
        out._goal = so3.normalize(np.asarray(data["goal"], dtype=float))
        out._stepper = None
        return out

    def __repr__(self) -> str:
        return f"OrientationDMP(tau={self.tau:.4g} s, fitted={self.dmp.fitted})"
