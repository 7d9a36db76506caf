"""Coupling terms of the transformation system: obstacle avoidance, user callbacks.

A coupling term adds an acceleration to (A10) while the DMP runs
(:meth:`wbc.learning.stepper.PhaseStepper.add_coupling`,
:meth:`wbc.learning.stage.StagePrimitive.add_coupling`)::

    tau^2 d²y/dt² = K (g~ - y) - D tau dy/dt + h(s) + tau^2 C(t, y, dy/dt, tau)

Any callable ``C(t, y, yd, tau) -> d²y/dt²`` (arrays over the DMP's dimensions, in
its units per s²; ``yd`` in phase time) is one; :class:`ObstacleAvoidance` is the
published one below.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["ObstacleAvoidance", "hoffmann_acceleration"]


def hoffmann_acceleration(y: ArrayLike, yd: ArrayLike, obstacles: ArrayLike, tau: float,
                          gamma: float = 1000.0, beta: float = 20.0 / math.pi
                          ) -> NDArray[np.float64]:
    """The obstacle-avoidance coupling of Hoffmann et al. (2009), eq. (6)-(7), as an
    acceleration [unit/s²] of a 2-D or 3-D DMP.

    Hoffmann et al. write ``tau dv/dt = ... + p(x, v)`` with ``v = tau dx/dt`` and, for
    each point obstacle ``o``, ``p = gamma R v phi exp(-beta phi)``: ``phi`` is the
    angle between the velocity and the direction to the obstacle, ``R`` the rotation
    by 90 degrees about ``(o - x) x v`` (it turns the velocity away from the
    obstacle).  So ``d²x/dt² += gamma R dx/dt phi exp(-beta phi) / tau``, summed over
    the obstacles.  (movement_primitives' ``obstacle_avoidance_acceleration_3d`` adds
    the same term with ``dx/dt`` for ``v``, i.e. it equals this one at ``tau = 1 s``.)
    The term does not depend on the distance to the obstacle, only on the heading.
    """
    y = np.asarray(y, dtype=float)
    yd = np.asarray(yd, dtype=float)
    obs = np.atleast_2d(np.asarray(obstacles, dtype=float))
    n = y.shape[0]
    if n not in (2, 3):
        raise ValueError(f"the obstacle avoidance acts on 2-D or 3-D positions, got {n}-D")
    out = np.zeros(n)
    speed = float(np.linalg.norm(yd))
    if speed == 0.0 or obs.size == 0:
        return out
    v3 = np.r_[yd, 0.0] if n == 2 else yd
    for o in obs:
        d = o - y
        d3 = np.r_[d, 0.0] if n == 2 else d
        dist = float(np.linalg.norm(d3))
        if dist == 0.0:
            continue
        phi = math.acos(max(-1.0, min(1.0, float(d3 @ v3) / (dist * speed))))
        axis = np.cross(d3, v3)
        na = float(np.linalg.norm(axis))
        if na == 0.0:  # heading straight at (or away from) it: any side will do
            p = np.zeros(3)
            p[int(np.argmin(np.abs(v3)))] = 1.0
            axis = np.cross(v3, p)
            na = float(np.linalg.norm(axis))
        k = axis / na
        rv = np.cross(k, v3) + k * float(k @ v3)  # Rodrigues at 90 degrees
        out += (gamma * phi * math.exp(-beta * phi) / tau) * rv[:n]
    return out


class ObstacleAvoidance:
    """Hoffmann et al. (2009) obstacle avoidance as a coupling term (see
    :func:`hoffmann_acceleration`; ``gamma = 1000``, ``beta = 20 / pi`` as published).

    ``obstacles`` (``(m, n)``, the DMP's units) may be changed between ticks (a moving
    obstacle); an empty array switches the term off.
    """

    def __init__(self, obstacles: ArrayLike, gamma: float = 1000.0,
                 beta: float = 20.0 / math.pi) -> None:
        for name, v in (("gamma", gamma), ("beta", beta)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        self.gamma = float(gamma)
        self.beta = float(beta)
        self.obstacles = obstacles

    @property
    def obstacles(self) -> NDArray[np.float64]:
        return self._obstacles

    @obstacles.setter
    def obstacles(self, value: ArrayLike) -> None:
        a = np.atleast_2d(np.asarray(value, dtype=float))
        if a.size and (a.shape[1] not in (2, 3) or not np.all(np.isfinite(a))):
            raise ValueError(f"obstacles must be finite 2-D or 3-D points, got shape {a.shape}")
        self._obstacles = a

    def __call__(self, t: float, y: NDArray[np.float64], yd: NDArray[np.float64],
                 tau: float) -> NDArray[np.float64]:
        return hoffmann_acceleration(y, yd, self._obstacles, tau, self.gamma, self.beta)

    def __repr__(self) -> str:
        return (f"ObstacleAvoidance({len(self._obstacles)} obstacles, gamma={self.gamma:g}, "
                f"beta={self.beta:.4g})")
