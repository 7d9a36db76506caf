"""Time profiles shared by the world, the teacher and the carry loop.

The minimum-jerk profile of Flash & Hogan (1985), ``φ(s) = 10 s^3 - 15 s^4 +
6 s^5`` on ``s`` in [0, 1] (held at 0 before and at 1 after), is what human
point-to-point motions follow: the partner's approach, grip and lift
(:mod:`wbc.world.partner`), the scripted obstacle paths
(:mod:`wbc.world.obstacles`), the simulated teacher (:mod:`wbc.transport.teach`)
and the carry's force ramps (:mod:`wbc.transport.loop`).  ``s`` is
dimensionless (time over the motion's duration); the derivatives are with
respect to ``s`` (divide by the duration for 1/s).
"""

from __future__ import annotations

import numpy as np


def min_jerk(s: float) -> float:
    """``φ(s) = 10 s^3 - 15 s^4 + 6 s^5``, clipped to [0, 1] outside [0, 1]."""
    s = 0.0 if s <= 0.0 else 1.0 if s >= 1.0 else s
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def min_jerk_derivatives(s: float) -> tuple[float, float]:
    """``(φ'(s), φ''(s))``: ``30 s^2 (1 - s)^2``, ``60 s (1 - s)(1 - 2 s)`` (0 outside (0, 1))."""
    if s <= 0.0 or s >= 1.0:
        return 0.0, 0.0
    return 30.0 * s * s * (1.0 - s) ** 2, 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)


def min_jerk_array(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised ``(φ(s), φ'(s))`` over an array of ``s`` (clipped to [0, 1])."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s)), 30.0 * s * s * (1.0 - s) ** 2
