"""The partner's planned hand path: the carry's waypoints, bowed as human hand paths are.

NOTES.md section 5: the partner carries the box by the scenario's ``carry``
displacement.  :class:`CarryPath` is that displacement (m, world, box centre)
as a function of a phase in [0, 1], piecewise linear through the waypoints by
arc length; :mod:`wbc.world.partner` runs the phase on a minimum-jerk profile
(Flash & Hogan 1985) at the person's own pace.  Hand paths are straight only
to a first approximation: :func:`bow_vector` is the sideways bow the partner
adds (Atkeson & Hollerbach 1985; Flash 1987; Uno, Kawato & Suzuki 1989).
docs/world.md section 6.
"""

from __future__ import annotations

import numpy as np


class CarryPath:
    """The carry displacement (m, world) as a function of a phase in [0, 1]:
    piecewise linear through ``waypoints`` to ``displacement``, by arc length."""

    def __init__(self, displacement: np.ndarray, waypoints: list[np.ndarray]) -> None:
        pts = [np.zeros(3), *[np.asarray(w, float) for w in waypoints],
               np.asarray(displacement, float)]
        self.points = np.array(pts)
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self.cum[-1])

    def at(self, phase: float) -> np.ndarray:
        return self.at_with_tangent(phase)[0]

    def at_with_tangent(self, phase: float) -> tuple[np.ndarray, np.ndarray]:
        """Point and derivative with respect to the phase (m per unit phase)."""
        if self.length <= 0.0:
            return self.points[-1].copy(), np.zeros(3)
        s = min(max(phase, 0.0), 1.0) * self.length
        i = int(np.searchsorted(self.cum, s, side="right") - 1)
        i = min(max(i, 0), len(self.points) - 2)
        seg = self.cum[i + 1] - self.cum[i]
        w = 0.0 if seg <= 0 else (s - self.cum[i]) / seg
        d = self.points[i + 1] - self.points[i]
        tangent = d / seg * self.length if seg > 0 else np.zeros(3)
        return self.points[i] + w * d, tangent


def bow_vector(u: np.ndarray, path: CarryPath, curvature: float, side: float) -> np.ndarray:
    """The largest deviation of the hands' path from the straight line (m,
    world), reached half-way: ``curvature`` (the person's ``path_curvature``)
    x the path's length, in the horizontal plane, across the path's
    horizontal direction (hand paths of lateral arm movements bow in the
    horizontal plane, towards or away from the body; Flash 1987; Uno, Kawato
    & Suzuki 1989), towards the body for ``side`` (the person's ``path_bow``)
    >= 0: along ``u``, the squeeze axis (world), which points from the robot
    to the partner, i.e. off the box."""
    if curvature <= 0 or path.length <= 0:
        return np.zeros(3)
    u = np.asarray(u, float)
    d = path.points[-1] - path.points[0]
    h = np.array([d[0], d[1], 0.0])
    n = np.array([-h[1], h[0], 0.0])
    if np.linalg.norm(n) < 1e-9 * max(np.linalg.norm(d), 1e-12):
        n = np.array([u[0], u[1], 0.0])       # a vertical path: bow along u
    n /= np.linalg.norm(n)
    if n @ u < 0:
        n = -n
    sign = 1.0 if side >= 0 else -1.0
    return sign * curvature * path.length * n
