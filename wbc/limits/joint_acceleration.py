"""Joint acceleration limits: ``|q'_k - q'_{k-1}| <= a_max dt`` (beyond the paper).

``q'_{k-1}`` is the previous command the stack sent (:meth:`Limit.command_sent`,
called by :meth:`wbc.stack.Stack.step` with every command, the hold included;
a caller that sends something else, e.g. holds the arm still itself, reports
it the same way).  Before the first command the arm is taken to be at rest.

Why.  A position-servoed arm (Baxter's joint position mode, ``wbc/world/servo.py``)
cannot follow a step in the commanded velocity: the step is a torque impulse
the PD servo spreads over its own bandwidth, and while it does, the joints are
off their coordinated, EE-preserving motion.  In the carry, the repulsion that
saturates at ``L_min`` drove the shoulder to its 1.5 rad/s limit within one
tick; the EE's orientation fell 12 mrad behind and the squeeze jolted by 4 N
(docs/transport.md).  A bound on the change of ``q'`` per tick turns such a
step into a ramp the servo follows.

The box, per joint, intersected with the other limits' (always non-empty):

1. ``P``: the joint position and velocity limits of the stack (the
   ``companions``; the robot description's limits if none were given), with
   the stack's rule for a joint already beyond its position limit
   (:meth:`wbc.stack.Stack.constraints`: sent back at the velocity limit);
2. braking (viability): the joint must stay able to stop before its position
   limit at ``a_max``: ``q + q' dt + q'^2 / (2 a_max) <= q_max`` (and
   symmetrically at ``q_min``), i.e.
   ``q' <= a_max (-dt + sqrt(dt^2 + 2 (q_max - q) / a_max))``.  Without it a
   joint that reaches its position limit at speed needs an infinite
   deceleration; with it, and the command integrated exactly
   (``q_{k+1} = q_k + q'_k dt``), decelerating by ``a_max dt`` is always
   allowed, so the three never conflict;
3. ``A``: ``[q'_{k-1} - a_max dt, q'_{k-1} + a_max dt]``.

Where they do conflict (the joints were pushed, the command was integrated
from the measured joints, ``dt`` or the limits changed, a first command at
speed), the position and velocity limits win over braking, and braking over
acceleration: each stage keeps the point of what is left nearest to the next
stage's interval, i.e. the command closest to the previous one that the
position and velocity limits allow.  The joints so relaxed are listed in
:attr:`relaxed` and in the command's ``warnings``.

Values (rad/s^2, per joint, in the stack YAML): see ``tasks/carry.yaml``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from wbc.errors import ConfigError
from wbc.limits.base import Limit, back_at_limit_speed
from wbc.robot.model import RobotModel
from wbc.tasks.base import TickContext


def _narrow(lo: np.ndarray, hi: np.ndarray, lo2: np.ndarray, hi2: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``[lo, hi] ∩ [lo2, hi2]``; where empty, the point of ``[lo, hi]`` (non-empty)
    nearest to ``[lo2, hi2]``.  Also returns where it was empty."""
    nlo = np.maximum(lo, lo2)
    nhi = np.minimum(hi, hi2)
    empty = nlo > nhi
    if empty.any():
        below = empty & (hi2 < lo)      # the wanted interval lies below [lo, hi]
        above = empty & ~below
        nlo = np.where(below, lo, np.where(above, hi, nlo))
        nhi = np.where(empty, nlo, nhi)
    return nlo, nhi, empty


class JointAccelerationLimit(Limit):
    """``|q' - q'_prev| <= a_max dt`` with braking before the position limits;
    see the module docstring.

    Args:
        robot: the robot model (its controlled joints).
        a_max: rad/s^2, one value for all joints, a sequence (one per
            velocity entry) or a mapping ``{joint name: value}`` naming every
            controlled joint (a floating base's velocities are not limited:
            leave it out).
        companions: the stack's other box limits (joint position, velocity)
            the bound must stay compatible with; default: the robot
            description's position and velocity limits.
        braking: add the braking bound (item 2 of the module docstring).
    """

    name = "joint_acceleration"

    def __init__(self, robot: RobotModel, a_max: float | Sequence[float] | Mapping[str, float],
                 companions: Sequence[Limit] = (), braking: bool = True) -> None:
        n = robot.nv
        fb = robot.floating_joint
        actuated = [j for j in robot.joint_names if j != fb]
        if isinstance(a_max, Mapping):
            for j in a_max:
                if j == fb:
                    raise ConfigError("a floating base has no limits: its velocities are free "
                                      "variables", field=f"a_max.{j}", value=j)
                if j not in robot.joint_names:
                    raise ConfigError(f"not a controlled joint; controlled: {actuated}",
                                      field=f"a_max.{j}", value=j)
            missing = [j for j in actuated if j not in a_max]
            if missing:
                raise ConfigError(f"a_max misses the controlled joints {missing}",
                                  field="a_max", value=dict(a_max))
            a = np.full(n, np.inf)
            for j in actuated:
                info = robot.joints[j]
                a[info.idx_v:info.idx_v + info.nv] = float(a_max[j])
        else:
            a = np.broadcast_to(np.asarray(a_max, dtype=float), (n,)).copy() \
                if np.ndim(a_max) == 0 else np.asarray(a_max, dtype=float)
            if a.shape != (n,):
                raise ValueError(f"a_max needs 1 or {n} values (rad/s^2), got {a.shape[0]}")
            if fb is not None:
                info = robot.joints[fb]
                a[info.idx_v:info.idx_v + info.nv] = np.inf
        limited = np.isfinite(a) if fb is not None else np.ones(n, dtype=bool)
        if not (np.all(a[limited] > 0) and np.all(np.isfinite(a[limited]))):
            raise ConfigError("a_max must be finite and > 0 rad/s^2", field="a_max",
                              value=a.tolist())
        self.a_max = a
        #: the velocity entries without a bound (a floating base), or None
        self._free = None if np.all(np.isfinite(a)) else ~np.isfinite(a)
        self.companions = list(companions)
        self.braking = bool(braking)
        self.joint_names = list(robot.dof_names)   # one per velocity entry
        self._q_min = robot.limits.q_min.copy()
        self._q_max = robot.limits.q_max.copy()
        self._v_max = robot.limits.v_max.copy()
        self._bind_positions()
        #: the previous command (rad/s) the bound is centred on
        self.previous = np.zeros(n)
        #: joints whose acceleration bound was relaxed at the last tick (names)
        self.relaxed: list[str] = []
        self.warnings: list[str] = []

    def _bind_positions(self) -> None:
        for c in self.companions:
            if hasattr(c, "q_min") and hasattr(c, "q_max"):
                self._q_min, self._q_max = c.q_min, c.q_max

    def set_companions(self, companions: Sequence[Limit]) -> None:
        """The stack's position / velocity limits this bound must stay compatible with."""
        self.companions = [c for c in companions if c is not self]
        self._bind_positions()

    def command_sent(self, q_dot: np.ndarray) -> None:
        """Record the command (rad/s) actually sent: the next bound is centred on it."""
        self.previous = np.array(q_dot, dtype=float, copy=True)

    def reset(self, q_dot: np.ndarray | None = None) -> None:
        """Forget the previous command: at rest (``q_dot`` None) or ``q_dot`` (rad/s)."""
        self.previous = np.zeros_like(self.a_max) if q_dot is None else \
            np.array(q_dot, dtype=float, copy=True)

    def _others(self, robot: RobotModel, ctx: TickContext) -> tuple[np.ndarray, np.ndarray]:
        """The position and velocity limits' box, with the stack's beyond-the-limit rule."""
        lb = ub = None
        for c in self.companions:
            box = c.box(robot, ctx)
            if box is not None:
                lb = box[0] if lb is None else np.maximum(lb, box[0])
                ub = box[1] if ub is None else np.minimum(ub, box[1])
        if lb is None:   # no companions: the robot description's limits
            q = robot.dof_positions(robot.q if ctx.q_ref is None else ctx.q_ref)
            lb = np.maximum((self._q_min - q) / ctx.dt, -self._v_max)
            ub = np.minimum((self._q_max - q) / ctx.dt, self._v_max)
        lb, ub, _ = back_at_limit_speed(lb, ub)   # the stack's rule (Stack.constraints)
        return lb, ub

    def box(self, robot: RobotModel, ctx: TickContext) -> tuple[np.ndarray, np.ndarray]:
        dt = ctx.dt
        a = self.a_max
        lo, hi = self._others(robot, ctx)
        if self.braking:
            q = robot.dof_positions(robot.q if ctx.q_ref is None else ctx.q_ref)
            room_hi = np.maximum(self._q_max - q, 0.0)
            room_lo = np.maximum(q - self._q_min, 0.0)
            free = self._free
            if free is not None:   # a floating base: no bound (and no inf * 0)
                a = np.where(free, 1.0, a)
            b_hi = a * (np.sqrt(dt * dt + 2.0 * room_hi / a) - dt)
            b_lo = -a * (np.sqrt(dt * dt + 2.0 * room_lo / a) - dt)
            if free is not None:
                b_hi[free], b_lo[free] = np.inf, -np.inf
                a = self.a_max
            lo, hi, _ = _narrow(lo, hi, b_lo, b_hi)
        step = a * dt
        lo, hi, empty = _narrow(lo, hi, self.previous - step, self.previous + step)
        self.relaxed = [self.joint_names[i] for i in np.flatnonzero(empty)]
        self.warnings = [f"joint {j}: the acceleration limit conflicts with its position or "
                         "velocity limit; relaxed (the command nearest the previous one)"
                         for j in self.relaxed]
        return lo, hi
