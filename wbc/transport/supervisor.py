"""The separation supervisor: a carry-loop stage that keeps the person safe when
the avoidance runs out of room (issue 20).

The paper's avoidance (A19-A21) moves the elbow in the pose task's null space:
one direction on a 7-DOF arm.  An obstacle coming from a direction that swivel
cannot escape, or joints already at their limits, defeat it.  The supervisor
(stage ``separation``, after ``obstacles``, before ``targets``) watches the
measured separation and acts on the carry's *pace*, the speed of the shared
phase (so the force DMP and the motion DMPs stay in phase):

- ``L``: the smallest measured robot-obstacle distance this tick (the obstacle
  source's pairs: the camera's, or the world's ground truth in the
  experiments without perception), m;
- ``v_close``: how fast it shrinks, ``-dL/dt`` through a first-order filter
  (``speed_filter`` s), m/s;
- ``v_r``: the robot's own speed towards the obstacle at the closest pair,
  ``n . (J_p q')`` with the measured joint velocities (``-n`` of (A19) points
  from the robot to the obstacle), m/s; the person's is ``v_h = v_close - v_r``
  (at least ``min_human_speed``; an obstacle just seen starts with the person
  taken as still and its speed builds up through the filter);
- ISO/TS 15066's protective separation distance
  ``S_p = v_h (T_r + T_s) + v_r (T_r + T_s / 2) + C + Z_d + Z_r``
  (:mod:`wbc.config.separation`, with the formula's terms and values; ``v_r``
  counts only when it approaches), to be kept on top of ``L_stop``
  (``stop_distance``, the minimum separation kept): ``L >= L_stop + S_p``;
- solved for the robot's speed, the speed it may approach at:
  ``v_allow = (L - L_stop - v_h (T_r + T_s) - C - Z_d - Z_r) / (T_r + T_s / 2)``.

Its states, in order (the log's ``separation``, the figures' band):

1. ``clear``: the robot approaches no faster than ``v_allow`` (or moves away):
   the pace is the obstacle source's;
2. ``slow``: ``0 < v_allow < v_r``: the pace is scaled by ``v_allow / v_r``,
   ISO/TS 15066's speed reduction;
3. ``stop``: ``v_allow <= 0``: the person alone would come within ``L_stop``
   in the reaction and stopping time: the phase stops (the EE holds its
   target), the admittance keeps the squeeze (the box is still held) and the
   repulsion keeps moving the arm away: moving away from the person is always
   allowed (ISO/TS 15066 §5.5.4: only the robot's speed towards the person
   counts).

The pace falls at most at ``1 / stopping_time`` per second (the stop the
protective distance assumes) and rises back at most at ``1 / release_time``
(no jolt in the squeeze when the person has gone).  A more severe state is
taken at once; a less severe one only once it has held ``dwell_time`` (0.2 s),
so a distance hovering at a boundary does not flicker.  Every change of state is
said in the log, with ``L``, ``S_p`` and the speeds.  The robot point's speed
and the distances are the sensors' (joint state, obstacle pairs): the
controller sees no ground truth.

Not yet here (issue 20's first step): relaxing the EE directions the carry
needs least (the rotation about the squeeze axis) so that the repulsion gets a
second null-space direction; it needs a pose task whose rows can be dropped
at run time in the compiled tick.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from wbc.config.separation import SeparationConfig
from wbc.robot.capsules import ClosestPair
from wbc.robot.model import RobotModel
from wbc.transport.tick import Tick

#: the supervisor's states, by severity
STATES: tuple[str, ...] = ("clear", "slow", "stop")


def protective_distance(cfg: SeparationConfig, v_h: float, v_r: float) -> float:
    """ISO/TS 15066's ``S_p`` (m) for the person's and the robot's approach
    speeds ``v_h``, ``v_r`` (m/s, towards each other; a negative one counts as 0)."""
    v_h, v_r = max(float(v_h), 0.0), max(float(v_r), 0.0)
    T_r, T_s = cfg.reaction_time, cfg.stopping_time
    S_h = v_h * (T_r + T_s)
    S_r = v_r * T_r
    S_s = v_r * T_s / 2.0
    return S_h + S_r + S_s + cfg.intrusion + cfg.sensor_uncertainty + cfg.robot_uncertainty


def allowed_speed(cfg: SeparationConfig, room: float, v_h: float) -> float:
    """ISO/TS 15066's (1) solved for the robot's approach speed (m/s): the
    fastest ``v_r`` with ``S_p(v_h, v_r) <= room`` (``room = L - L_stop``, m);
    negative when the person alone uses up the room."""
    T_r, T_s = cfg.reaction_time, cfg.stopping_time
    rest = (room - max(float(v_h), 0.0) * (T_r + T_s) - cfg.intrusion
            - cfg.sensor_uncertainty - cfg.robot_uncertainty)
    return rest / (T_r + T_s / 2.0)


@dataclass
class SeparationStatus:
    """What the supervisor measured and decided this tick (SI units)."""

    state: str = "clear"
    distance: float = float("inf")
    closing_speed: float = 0.0
    robot_speed: float = 0.0
    human_speed: float = 0.0
    protective: float = 0.0
    allowed: float = float("inf")
    scale: float = 1.0


class SeparationSupervisor:
    """Stage ``separation`` (module docstring).

    Args:
        model: the controller's robot model (its kinematics at the measured
            joints, updated by the ``sense`` stage this tick).
        config: the supervisor's settings.
        dt: the control period (s).
        L_min: the repulsion's L_min (m): ``stop_distance`` defaults to half of it.
    """

    name = "separation"

    def __init__(self, model: RobotModel, config: SeparationConfig, dt: float,
                 L_min: float = 0.1) -> None:
        self.model = model
        self.config = config
        self.dt = float(dt)
        self.stop_distance = (config.stop_distance if config.stop_distance is not None
                              else 0.5 * float(L_min))
        self.status = SeparationStatus()
        self._L: float | None = None
        self._v = 0.0
        self._scale = 1.0
        self._calm = 0.0       # s the current tick's less severe state has held

    def reset(self) -> None:
        """Forget the speed estimate and the pace (a new run)."""
        self.status = SeparationStatus()
        self._L, self._v, self._scale, self._calm = None, 0.0, 1.0, 0.0

    def robot_speed(self, pair: ClosestPair, dq: np.ndarray) -> float:
        """The robot point's speed towards the obstacle (m/s): ``-n . J_p q'``."""
        J = self.model.point_jacobian(pair.frame_id, np.asarray(pair.p_robot, float))
        return float(-np.dot(pair.normal, J @ dq))

    def measure(self, pairs: Sequence[ClosestPair], dq: np.ndarray) -> SeparationStatus:
        """Update the estimates from this tick's pairs and joint velocities."""
        cfg, st = self.config, SeparationStatus()
        good = [p for p in pairs if np.isfinite(p.distance)]
        if not good:
            self._L, self._v = None, 0.0
            return st
        p = min(good, key=lambda p: p.distance)
        L = float(p.distance)
        st.robot_speed = (self.robot_speed(p, dq) if len(dq) and np.all(np.isfinite(dq))
                          else 0.0)
        if self._L is None:          # a new obstacle: no speed yet, the person taken as still
            self._v = st.robot_speed
        else:
            a = self.dt / (cfg.speed_filter + self.dt)
            self._v += a * (-(L - self._L) / self.dt - self._v)
        self._L = L
        st.distance, st.closing_speed = L, self._v
        st.human_speed = max(self._v - st.robot_speed, cfg.min_human_speed, 0.0)
        st.protective = protective_distance(cfg, st.human_speed, st.robot_speed)
        st.allowed = allowed_speed(cfg, L - self.stop_distance, st.human_speed)
        return st

    @staticmethod
    def target_scale(st: SeparationStatus) -> float:
        """The pace scale the speeds allow: 1 while the robot approaches no faster
        than ``v_allow``, ``v_allow / v_r`` above, 0 when ``v_allow <= 0``."""
        if st.allowed <= 0.0:
            return 0.0
        if st.robot_speed <= st.allowed:
            return 1.0
        return float(st.allowed / st.robot_speed)

    def __call__(self, tick: Tick) -> None:
        cfg = self.config
        st = self.measure(tick.pairs, tick.dq)
        want = self.target_scale(st)
        down, up = self.dt / cfg.stopping_time, self.dt / cfg.release_time
        state = "stop" if want <= 0.0 else ("slow" if want < 1.0 else "clear")
        prev = self.status.state
        if STATES.index(state) < STATES.index(prev):      # less severe: after dwell_time
            self._calm += self.dt
            if self._calm < cfg.dwell_time - 1e-9:
                state = prev
                want = min(want, self._scale) if prev == "slow" else 0.0
        else:
            self._calm = 0.0
        self._scale = float(np.clip(want, self._scale - down, self._scale + up))
        st.scale = self._scale
        st.state = state
        if st.state != prev:
            self._calm = 0.0
            tick.say(f"separation: {st.state} (L = {st.distance:.3f} m, protective distance "
                     f"S_p = {st.protective:.3f} m + stop distance {self.stop_distance:.3f} m; "
                     f"closing at {st.closing_speed:.2f} m/s, person {st.human_speed:.2f} m/s, "
                     f"robot {st.robot_speed:.2f} m/s, allowed {st.allowed:.2f} m/s)")
        self.status = st
        tick.pace *= self._scale
        tick.separation = st.state
        tick.protective = st.protective
