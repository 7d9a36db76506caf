"""Temporal handling: a 30 Hz camera, a faster controller, stale frames and dropouts.

NOTES.md sections 4-5: the Kinect gives a frame every 33 ms; the controller
ticks faster (Baxter: 100 Hz) and must never wait on the camera, nor forget an
obstacle because the camera stopped.  :class:`ObstacleTracker` sits between
the robot interface and the stack; every control tick::

    state = tracker.tick(now, q, robot.depth_frame())
    stack.step(q, state.pairs)          # repulsion task (A19) and β (A29)
    # and scale the trajectory's time and the commanded speed by state.speed_scale

What it does:

1. **Latest frame, with its timestamp.**  A frame with a new ``seq`` is run
   through :class:`~wbc.perception.pipeline.Perception` with the joint
   configuration *at the frame's exposure time* ``frame.t`` (interpolated in a
   short history of the joint states the tracker is given each tick), so the
   self filter matches the robot the camera saw, not the robot now.
2. **Every tick, the pairs at the current configuration.**  The obstacle
   points (world frame) of the latest frame are re-measured against the robot at
   ``q`` now (:meth:`Perception.pairs_at`, a fraction of a millisecond).
3. **Staleness policy** (``timing`` in the config), with ``age = now - frame.t``:

   - ``fresh`` (``age <= fresh_timeout``, 0.1 s = 3 frames): pairs as measured;
     ``speed_scale = 1``.
   - ``stale`` (``fresh_timeout < age < stop_timeout``): the last obstacles are
     **kept** (never dropped), and every distance shrinks by
     ``obstacle_speed * (age - fresh_timeout)`` -- how far an obstacle may have
     come closer unseen -- so the repulsion grows and β falls as the frame ages;
     ``speed_scale`` falls linearly from 1 to 0: the controller slows down.
   - ``stop`` (``age >= stop_timeout``, 0.5 s): ``speed_scale = 0``; the
     controller must stop (hold its position; the transport loop holds the
     trajectory's phase).  Pairs are still given (shrunk), so a controller that
     keeps the EE still still pushes the arm away.
   - ``no_frame`` (no frame yet): ``speed_scale = 0``: do not start moving
     blind.

   A frame that goes back in time (``frame.t`` older than the one in use) is
   ignored.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np

from wbc.interface import DepthFrame
from wbc.perception.config import TimingConfig
from wbc.perception.distance import min_distance
from wbc.perception.motion import MotionFilter
from wbc.perception.pipeline import Perception, PerceptionResult
from wbc.robot.capsules import ClosestPair


class FrameStatus(str, Enum):
    """How current the obstacle information is (module docstring)."""

    NO_FRAME = "no_frame"
    FRESH = "fresh"
    STALE = "stale"
    STOP = "stop"


@dataclass(frozen=True)
class ObstacleState:
    """What the controller gets each tick.

    ``t``: the tick's time (s); ``status`` and ``age`` (s, ``t - frame.t``, inf
    without a frame); ``speed_scale`` in [0, 1]: the factor for the trajectory's
    time rate and the commanded joint speeds (0: stop); ``pairs``: closest pairs
    at the tick's configuration, distances shrunk when stale (nearest first);
    ``margin``: by how much they were shrunk (m); ``result``: the latest frame's
    :class:`PerceptionResult`; ``new_frame``: a frame was processed this tick.
    """

    t: float
    status: FrameStatus
    age: float
    speed_scale: float
    pairs: list[ClosestPair]
    margin: float
    result: PerceptionResult | None
    new_frame: bool

    @property
    def min_distance(self) -> float:
        """Smallest ``L`` of :attr:`pairs` (m, +inf when none)."""
        return min_distance(self.pairs)

    @property
    def must_stop(self) -> bool:
        """True when the controller must not move (``speed_scale == 0``)."""
        return self.speed_scale <= 0.0


class JointHistory:
    """Joint configurations over the last ``span`` seconds, for the configuration
    at a frame's exposure time (linear interpolation; clamped at the ends)."""

    def __init__(self, span: float = 1.0) -> None:
        self.span = float(span)
        self._t: deque[float] = deque()
        self._q: deque[np.ndarray] = deque()

    def __len__(self) -> int:
        return len(self._t)

    def record(self, t: float, q: np.ndarray) -> None:
        """Add the configuration ``q`` (rad) measured at ``t`` (s); older samples
        than ``span`` before it are forgotten.  Times must not decrease."""
        if self._t and t < self._t[-1]:
            raise ValueError(f"joint state time went back: {t} < {self._t[-1]}")
        if self._t and t == self._t[-1]:
            self._q[-1] = np.array(q, float)
            return
        self._t.append(float(t))
        self._q.append(np.array(q, float))
        while len(self._t) > 2 and self._t[1] < t - self.span:
            self._t.popleft()
            self._q.popleft()

    def at(self, t: float) -> np.ndarray:
        """Configuration (rad) at ``t`` (s)."""
        if not self._t:
            raise RuntimeError("no joint state recorded yet")
        ts = self._t
        if t <= ts[0]:
            return self._q[0].copy()
        if t >= ts[-1]:
            return self._q[-1].copy()
        tl = list(ts)
        i = int(np.searchsorted(tl, t))          # ts[i-1] < t <= ts[i]
        t0, t1 = tl[i - 1], tl[i]
        a = (t - t0) / (t1 - t0)
        return (1.0 - a) * self._q[i - 1] + a * self._q[i]


def shrink(pairs: list[ClosestPair], delta: float) -> list[ClosestPair]:
    """The pairs with each obstacle point moved ``delta`` (m) towards the robot
    along its normal: ``L - delta``."""
    if delta <= 0.0:
        return list(pairs)
    return [replace(p, p_obstacle=p.p_obstacle + delta * p.normal, distance=p.distance - delta)
            for p in pairs]


class ObstacleTracker:
    """Latest-frame perception with a staleness policy (module docstring).

    ``perception``: the pipeline; ``timing``: the policy (default: the
    perception config's ``timing`` section).
    """

    def __init__(self, perception: Perception, timing: TimingConfig | None = None) -> None:
        self.perception = perception
        self.timing = timing or perception.config.timing
        self.history = JointHistory(self.timing.history)
        mc = perception.config.motion
        #: constant-velocity tracks of the clusters (None: frames held as seen)
        self.motion = (MotionFilter(mc.alpha, mc.beta, mc.gate, mc.v_max, mc.horizon,
                                    mc.shape_gain, mc.smooth, mc.max_lag)
                       if mc.method == "constant_velocity" else None)
        self.result: PerceptionResult | None = None
        self.frames = 0            #: frames processed
        self.ignored = 0           #: frames ignored (repeated or out of order)

    def policy(self, age: float) -> tuple[FrameStatus, float, float]:
        """``(status, speed_scale, margin)`` for a frame ``age`` s old (inf: none)."""
        tm = self.timing
        if not np.isfinite(age):
            return FrameStatus.NO_FRAME, 0.0, 0.0
        margin = tm.obstacle_speed * max(0.0, age - tm.fresh_timeout)
        if age <= tm.fresh_timeout:
            return FrameStatus.FRESH, 1.0, 0.0
        if age < tm.stop_timeout:
            return (FrameStatus.STALE,
                    (tm.stop_timeout - age) / (tm.stop_timeout - tm.fresh_timeout), margin)
        return FrameStatus.STOP, 0.0, margin

    def tick(self, now: float, q: np.ndarray, frame: DepthFrame | None = None) -> ObstacleState:
        """One control tick at time ``now`` (s) with the measured configuration
        ``q`` (rad) and the robot's latest depth frame (or None)."""
        self.history.record(now, q)
        new = False
        if frame is not None:
            last = self.result
            if last is None or (frame.seq != last.seq and frame.t > last.t):
                self.result = self.perception.update(frame, self.history.at(frame.t))
                if self.motion is not None:
                    self.motion.update(self.result)
                self.frames += 1
                new = True
            elif frame.seq != last.seq:
                self.ignored += 1
        r = self.result
        age = float(now - r.t) if r is not None else float("inf")
        status, scale, margin = self.policy(age)
        pairs: list[ClosestPair] = []
        if r is not None:
            moved = r if self.motion is None else self.motion.predict(r, float(now))
            pairs = shrink(self.perception.pairs_at(q, moved), margin)
        return ObstacleState(float(now), status, age, float(scale), pairs, float(margin), r, new)
