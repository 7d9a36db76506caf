"""The partner's pace: the shared phase slows while the partner holds the box back.

NOTES.md section 1: the motion DMPs and the force DMP run on one phase, which
the carry advances by ``pace dt`` a tick (:class:`wbc.transport.stages.Targets`).
The partner carries to their own timing, not the DMP's: a person who starts
late, walks slower or yields to the robot's resistance a moment later
(docs/world.md, "Held back") lags the robot along the carry.  The robot's arm
is stiff along the path (the admittance acts on the squeeze axis only), so the
lag becomes a shear on the box: the box is pulled backwards out of the pad's
grip.  Partner 182 (seeds 129-192, force control) felt 3.6-4.4 N of it for 1.5
s; the box slid under the palms and two slip reflexes followed, 3.13 N of
error (docs/transport.md, "Session 12").

Dynamical movement primitives have an answer for a robot that should not run
ahead of what it is coupled to: *phase stopping* (Ijspeert, Nakanishi,
Hoffmann, Pastor & Schaal, "Dynamical movement primitives: learning attractor
models for motor behaviors", Neural Computation 25(2), 2013, section 3.3:
``τ ẋ = −α_x x / (1 + α_px |ỹ − y|²)``): the canonical system slows with a
tracking error, and every DMP on the phase slows with it, in step.  Here the
error is the one a co-carrier feels, the measured shear along the carry: a dyad
that carries an object leads and follows through the force between them (Reed &
Peshkin, IEEE Trans. Haptics 1(2), 2008).

With ``F`` the F/T force on the pad (world, N: the environment's on the pad)
and ``u`` the unit direction of the path's velocity, horizontal and across the
squeeze axis (m/s, the DMP sample's; the vertical and the squeeze axis are left
to the lift and the admittance), the shear holding the robot back is
``e = max(0, −F·u)`` (N) and the pace factor's target

    r* = 1 / (1 + (max(0, e − deadband) / shear_scale)²),

followed through a first-order filter of ``time_constant`` (s) so that the
phase, and with it the pose task's feed-forward ``pace x_d'``, changes
smoothly.  ``r`` multiplies the pace the stages before it allow (the obstacle
source's, the separation supervisor's).  A partner who pushes ahead (``F·u > 0``)
or stands still with the box (no path velocity) leaves the pace alone: the
robot never speeds up past its own DMP.  ``deadband`` 1.5 N: a partner who
follows with their reaction delay drags on the box by 0.2-1.2 N on average
(partners 1-4, force control), and without it every carry ran ~0.8 s late,
which moved the approaches' forearms onto other postures (docs/transport.md,
"Session 12").  ``shear_scale`` 3 N: the pace halves at 4.5 N of shear, half
of what the pad's friction holds across the carry beyond the box's weight
with the default box (0.6 x 13-18 N squeeze against 4.9 N of weight per side:
6-9.5 N); the partner's own yield (``pace_yield``) is 5-15 N.
"""

from __future__ import annotations

import numpy as np

#: m/s, a path slower than this has no direction: no slowing
MIN_PATH_SPEED = 1e-4


class PartnerPacing:
    """``step(force, velocity, squeeze_axis, dt)``: the pace factor in (0, 1]
    for this tick; see the module docstring.

    ``shear_scale``: N, the shear beyond ``deadband`` (N) at which the target
    factor is 1/2; ``time_constant``: s, of the factor's first-order filter."""

    def __init__(self, shear_scale: float = 3.0, time_constant: float = 0.1,
                 deadband: float = 1.5) -> None:
        if not (np.isfinite(shear_scale) and shear_scale > 0):
            raise ValueError(f"shear_scale must be > 0 N, got {shear_scale}")
        if not (np.isfinite(deadband) and deadband >= 0):
            raise ValueError(f"deadband must be >= 0 N, got {deadband}")
        if not (np.isfinite(time_constant) and time_constant >= 0):
            raise ValueError(f"time_constant must be >= 0 s, got {time_constant}")
        self.shear_scale = float(shear_scale)
        self.deadband = float(deadband)
        self.time_constant = float(time_constant)
        #: the factor (1 at rest) and the last shear (N) it was driven by
        self.factor = 1.0
        self.shear = 0.0

    @staticmethod
    def shear_against(force: np.ndarray, velocity: np.ndarray, squeeze_axis: np.ndarray) -> float:
        """``e = max(0, −F·u)`` (N): the force on the pad against the path's
        horizontal motion across the squeeze axis (world frame)."""
        n = np.asarray(squeeze_axis, dtype=float)
        n = n / np.linalg.norm(n)
        u = np.asarray(velocity, dtype=float)
        u = u - (u @ n) * n
        u[2] = 0.0
        speed = float(np.linalg.norm(u))
        if not speed > MIN_PATH_SPEED:
            return 0.0
        return max(0.0, -float(np.asarray(force, dtype=float) @ u) / speed)

    def target(self, shear: float) -> float:
        """``r* = 1 / (1 + (max(0, e − deadband) / shear_scale)²)`` for a shear ``e`` (N)."""
        return 1.0 / (1.0 + (max(float(shear) - self.deadband, 0.0) / self.shear_scale) ** 2)

    def step(self, force: np.ndarray, velocity: np.ndarray, squeeze_axis: np.ndarray,
             dt: float) -> float:
        """One tick of ``dt`` s: the factor after filtering towards ``r*``.  A
        force that is not finite (a faulty sensor) holds the factor."""
        if not np.all(np.isfinite(force)):
            return self.factor
        self.shear = self.shear_against(force, velocity, squeeze_axis)
        a = 1.0 if self.time_constant == 0.0 else dt / (self.time_constant + dt)
        self.factor += a * (self.target(self.shear) - self.factor)
        return self.factor
