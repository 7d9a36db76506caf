"""The control loop of the carry (NOTES §2-§3, the paper's Fig. B1 reproduction).

Every tick (100 Hz by default, Baxter's), :class:`CarryController`:

1. reads the sensors through :class:`wbc.interface.RobotInterface`: joint
   state, the latest F/T sample (50 Hz; held between samples);
2. steps the stage primitive: the DMP target position and velocity (world) and
   the expected squeeze force (N), on one phase;
3. runs the admittance controller (A14-A15) on the squeeze axis, turning the
   force error into the offset ``Δx`` of the EE target (world) and its rate
   ``Δx'``; before the cue the expected force is ramped in from zero over
   ``grasp_ramp`` s (minimum jerk) so the pad squeezes in instead of striking
   the box, and the admittance's force gain is scaled by ``grasp_gain``: the
   box resting on its support is held there by friction, the stiffest thing
   the arm pushes against (its own compliance, ~1.8 kN/m, with the pose task's
   integral action in series), where the carry's gain rings at 10-12 Hz; the
   gain returns to the carry's over ``grasp_release`` s after the cue;
4. gets the closest robot-obstacle pairs from its :class:`ObstacleSource`
   (a stale camera slows the stage down, and at worst holds the arm still);
5. solves the stack (EE pose at ``x^_d = x_d + Δx`` with the feed-forward
   ``x^_d' = x_d' + Δx'``, so the arm follows the offset without the pose
   task's ``1/K_e`` lag; repulsion and posture blended by β) and sends
   ``θ_d = θ + q' dt`` (A30) with ``q'`` as velocity feed-forward.

Which ``θ``.  A position servo lags its target and gives way under load (the
squeeze and the box's weight deflect Baxter's joints by ~0.03 rad);
``θ_d = θ_measured + q' dt`` then moves the arm only a fraction of ``q' dt`` per
tick, and the EE error settles where ``K_e e`` makes up for it (measured here:
30-50 mm behind a carry at 5 cm/s).  So, by default (``integrate="command"``),
the task errors and Jacobians are taken at the measured joints but the command
is integrated from the previous one, ``θ_d = θ_c + q' dt``, ``θ_c <- θ_d``: the
EE error then has integral action, and lag and deflection no longer leave a
steady error.  ``θ_c`` is pulled back to the measured joints when they differ
by more than ``resync`` rad (the arm blocked or pushed), so it never winds up.
``integrate="measured"`` is the literal (A30).  The integral gain is the pose
task's ``K_e`` (5 1/s, the stack's) plus ``sag_gain`` (5 1/s) on the EE
position error, added to the target's feed-forward velocity: at 5 1/s alone
the sag under the box's weight as it is lifted, and the change of sag as an
avoidance moves the arm, left 6-10 mm of EE deviation for ~0.5 s; at 10 1/s
it stays under 5 mm.  ``avoid_sag_gain`` raises it while an obstacle is near,
by ``avoid_sag_gain (1 - β)``: as the avoidance's null-space motion slows
after the closest approach the servos (e0 24-38 mrad off its command, s0 up
to 17 mrad) change the EE's sag across the carry, and a gain that high in
free space would stiffen the lift-off instead (docs/transport.md).

The EE orientation is held at the grasp orientation (the paper keeps it
constant).  Before ``start_time`` the stage holds its start (the grasp); after
it ends, its goal.  A tick that the stack cannot solve holds position (the
stack's safe command); a force sensor that stops sending makes the loop hold
the arm still and, past the admittance controller's ``stop_after``, end the run
(``ControlLog.stopped``).  Every signal is logged (:class:`ControlLog`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import pinocchio as pin

from wbc.control.admittance import AdmittanceController, ForceStatus
from wbc.interface import RobotInterface
from wbc.learning.stage import StagePrimitive
from wbc.profiles import min_jerk
from wbc.robot.capsules import ClosestPair
from wbc.stack import Stack
from wbc.tasks import PostureTask


class ObstacleSource(Protocol):
    """Where the loop gets the closest robot-obstacle pairs each tick (world, m).

    A source may also have ``speed_scale`` (0-1, read after :meth:`pairs`): a
    perception source lowers it when its frames go stale, and the loop slows
    the stage (and the command) by it, holding still at 0.
    """

    def pairs(self, t: float, q: np.ndarray) -> Sequence[ClosestPair]:
        """Closest pairs at time ``t`` (s) for joint positions ``q`` (rad)."""
        ...



class NoObstacles:
    """An obstacle source that never sees anything (and never slows the carry)."""

    speed_scale = 1.0

    def pairs(self, t: float, q: np.ndarray) -> Sequence[ClosestPair]:
        return ()


@dataclass
class ControlLog:
    """Every signal of a run, one row per tick (SI units, world frame).

    ``ee`` the EE position from the controller's model at the measured joints;
    ``x_d`` the DMP target, ``offset`` the admittance offset (so the commanded
    target is ``x_d + offset``) and ``offset_n`` its component along the
    squeeze axis (m, > 0 towards the box); ``f_d`` the expected squeeze, ``f_meas`` the
    filtered measured squeeze, ``f_raw`` the latest raw F/T sample's squeeze
    (N) and ``f_t`` the time that sample was taken (s); ``beta``, ``min_dist``
    (m, inf without obstacle), ``ok`` (the QP solved), ``force_status``.
    """

    t: list[float] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    q_cmd: list[np.ndarray] = field(default_factory=list)
    ee: list[np.ndarray] = field(default_factory=list)
    x_d: list[np.ndarray] = field(default_factory=list)
    offset: list[np.ndarray] = field(default_factory=list)
    offset_n: list[float] = field(default_factory=list)
    f_d: list[float] = field(default_factory=list)
    f_meas: list[float] = field(default_factory=list)
    f_raw: list[float] = field(default_factory=list)
    f_t: list[float] = field(default_factory=list)
    beta: list[float] = field(default_factory=list)
    min_dist: list[float] = field(default_factory=list)
    ok: list[bool] = field(default_factory=list)
    force_status: list[str] = field(default_factory=list)
    stopped: str | None = None
    messages: list[str] = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        """The log as numpy arrays."""
        keys = ("t", "q", "q_cmd", "ee", "x_d", "offset", "offset_n", "f_d", "f_meas", "f_raw",
                "f_t",
                "beta", "min_dist", "ok")
        return {k: np.asarray(getattr(self, k)) for k in keys}


class CarryController:
    """The carry controller; see the module docstring.

    Args:
        robot: the robot (simulated or real).
        stack: the task stack (``tasks/carry.yaml`` in the experiments, the paper's
            ``tasks/avoid.yaml`` with the carry's repulsion and an acceleration
            limit); its robot model is the
            controller's own kinematics.
        stage: a Carry stage primitive (x, y, z and the squeeze force).
        admittance: the force controller, or None for position control only.
        obstacles: where obstacle pairs come from (default: none).
        rate: control rate (Hz).
        start_time: when the stage starts (s, the "lift" cue).
        integrate: ``"command"`` (default) or ``"measured"``: what ``θ`` the
            command is integrated from (see the module docstring).
        resync: rad; the integrated command is pulled back to the measured
            joints when they differ by more than this.
        grasp_ramp: s, the expected force is ramped in over this from the start.
        grasp_gain: the admittance's force gain is scaled by this before the cue,
            and back to 1 over ``grasp_release`` s after it (minimum jerk): the
            box leaves its support 0.5-0.7 s after the cue, and the full gain on
            a box still stuck there starts the 8-10 Hz ringing again.
        posture_reference: the reference of the posture task (A22-A23):
            ``"track"`` (default) the measured posture whenever no obstacle is
            within ``L_max`` (β = 1), held while one is, so the posture task asks
            for nothing in free space and brings the arm back to where it was
            when the obstacle came; ``"hold"`` the robot description's
            reference posture in free space, the posture at the obstacle's
            arrival while one is near; ``"grasp"`` the posture at the first
            tick; ``"model"`` the robot description's reference posture.
        posture_release: s; in ``"track"`` mode, when the obstacle has gone
            (β back to 1) the held reference is released towards the measured
            posture with this time constant (first order, per tick) instead of
            snapping to it; once it is within 1 mrad of the measured posture it
            tracks it again.  The snap ended the recovery's null-space motion
            (~0.2 rad/s) within one tick, a 3-4 N squeeze transient at the
            obstacle's departure; 0 is the snap.
        avoid_sag_gain: 1/s; the sag integral's gain rises to ``sag_gain +
            avoid_sag_gain`` as β falls to 0 (``sag_gain + avoid_sag_gain (1 - β)``,
            β of the last tick): the null-space motion of an avoidance changes
            the load the servos give way to, which the EE trails (see the module
            docstring); in free space (β = 1) nothing changes.
    """

    def __init__(self, robot: RobotInterface, stack: Stack, stage: StagePrimitive, *,
                 admittance: AdmittanceController | None = None,
                 obstacles: ObstacleSource | None = None, rate: float = 100.0,
                 start_time: float = 1.0, integrate: str = "command",
                 resync: float = 0.1, grasp_ramp: float = 0.5, grasp_gain: float = 0.5,
                 posture_reference: str = "track", sag_gain: float = 5.0,
                 grasp_release: float = 0.5, posture_release: float = 0.5,
                 avoid_sag_gain: float = 0.0) -> None:
        if not grasp_release >= 0:
            raise ValueError(f"grasp_release must be >= 0 s, got {grasp_release}")
        self.grasp_release = float(grasp_release)
        if not sag_gain >= 0:
            raise ValueError(f"sag_gain must be >= 0 1/s, got {sag_gain}")
        self.sag_gain = float(sag_gain)
        if not avoid_sag_gain >= 0:
            raise ValueError(f"avoid_sag_gain must be >= 0 1/s, got {avoid_sag_gain}")
        self.avoid_sag_gain = float(avoid_sag_gain)
        if posture_reference not in ("hold", "track", "grasp", "model"):
            raise ValueError("posture_reference must be 'hold', 'track', 'grasp' or 'model', "
                             f"got {posture_reference!r}")
        self._free = True
        self._releasing = False
        self.posture_reference = posture_reference
        if not posture_release >= 0:
            raise ValueError(f"posture_release must be >= 0 s, got {posture_release}")
        self.posture_release = float(posture_release)
        if not grasp_ramp >= 0:
            raise ValueError(f"grasp_ramp must be >= 0 s, got {grasp_ramp}")
        if not 0 < grasp_gain <= 1:
            raise ValueError(f"grasp_gain must be in (0, 1], got {grasp_gain}")
        self.grasp_ramp = float(grasp_ramp)
        self.grasp_gain = float(grasp_gain)
        if integrate not in ("command", "measured"):
            raise ValueError(f"integrate must be 'command' or 'measured', got {integrate!r}")
        self.integrate = integrate
        self.resync = float(resync)
        self._q_c: np.ndarray | None = None
        if stage.force is None:
            raise ValueError("the carry controller needs a Carry stage (with a force DMP)")
        if stack.pose is None:
            raise ValueError("the stack has no pose task to track the DMP with")
        if not rate > 0:
            raise ValueError(f"rate must be > 0 Hz, got {rate}")
        self.robot = robot
        self.stack = stack
        self.model = stack.robot
        self.stage = stage
        self.admittance = admittance
        self.obstacles = obstacles or NoObstacles()
        self.dt = 1.0 / rate
        self.start_time = float(start_time)
        names = tuple(robot.joint_names)
        if names != tuple(self.model.joint_names):
            raise ValueError(f"robot joints {names} differ from the model's "
                             f"{tuple(self.model.joint_names)}")
        self.stack.set_dt(self.dt)
        self.log = ControlLog()
        self._rotation: np.ndarray | None = None
        self._hold = stage.step(0.0)   # the stage's start sample, held until the cue

    def _release_reference(self, q: np.ndarray) -> None:
        """Move the posture tasks' references towards ``q`` by ``dt / posture_release``
        (first order); back to tracking ``q`` once within 1 mrad of it."""
        a = min(1.0, self.dt / self.posture_release)
        far = 0.0
        for lv in self.stack.levels:
            for wt in lv:
                task = wt.task
                if isinstance(task, PostureTask):
                    qi = q[task.index]
                    ref = task.reference + a * (qi - task.reference)
                    task.reference = ref
                    far = max(far, float(np.max(np.abs(ref - qi))) if ref.size else 0.0)
        if far < 1e-3:
            self._releasing = False
            self.stack.set_posture_reference(q)

    def _sample(self, t: float, scale: float = 1.0):
        if t < self.start_time:
            return self._hold, False
        if scale <= 0.0:
            self._last = getattr(self, "_last", self._hold)
            return self._last, False
        self._last = self.stage.step(self.dt * scale)
        return self._last, True

    def run(self, duration: float, on_tick: Callable[[int, int], None] | None = None
            ) -> ControlLog:
        """Run for ``duration`` s of robot time; ``on_tick(k, n)`` reports progress."""
        robot, model, stack, log = self.robot, self.model, self.stack, self.log
        clock = robot.clock
        t0 = clock.now()
        n = int(round(duration / self.dt))
        adm = self.admittance
        for k in range(n):
            t = t0 + k * self.dt
            js = robot.joint_state()
            q_meas = js.q
            if self._q_c is None or self.integrate == "measured":
                self._q_c = q_meas.copy()
            elif np.abs(self._q_c - q_meas).max() > self.resync:
                log.messages.append(f"t={t:.2f}: reference re-synchronised to the measured "
                                    f"joints (off by {np.abs(self._q_c - q_meas).max():.3f} rad)")
                self._q_c = q_meas.copy()
            q = q_meas
            model.update(q)
            ee_meas = model.ee_pose().translation.copy()
            if self._rotation is None:
                self._rotation = model.ee_pose().rotation.copy()
            R = self._rotation
            ws = robot.wrench()
            pairs = self.obstacles.pairs(t, q)
            scale = float(getattr(self.obstacles, "speed_scale", 1.0))
            sample, moving = self._sample(t, scale)
            f_d = float(sample.force)
            if self.grasp_ramp > 0 and t - t0 < self.grasp_ramp:
                f_d *= min_jerk((t - t0) / self.grasp_ramp)
            offset_w = np.zeros(3)
            offset_v = np.zeros(3)
            offset_n = 0.0
            status = "off"
            f_meas = float("nan")
            if ws is not None:
                f_meas = ws.squeeze
            if adm is not None:
                if ws is not None:
                    adm.observe(ws.t, ws.seq, -np.asarray(ws.force))   # robot-on-box
                gs = self.grasp_gain + (1.0 - self.grasp_gain) * (
                    min_jerk((t - self.start_time) / self.grasp_release)
                    if self.grasp_release > 0 else float(t >= self.start_time))
                off = adm.step(t, self.dt, np.array([0.0, 0.0, f_d]), gs,
                               integrate=t >= self.start_time)   # no integral on the stand
                offset_w = R @ off
                offset_n = float(off[2])
                offset_v = R @ adm.rate
                status = adm.status.value
                if adm.force is not None:
                    f_meas = float(adm.force[2])
                if adm.status is ForceStatus.STOP:
                    log.stopped = f"force sensor silent for {adm.stop_after} s at t = {t:.2f} s"
                    robot.command(q_meas)
                    break
            vel = np.zeros(6)
            if moving:
                vel[:3] = np.asarray(sample.velocity) * scale
            vel[:3] += offset_v            # x^_d' = x_d' + Δx' (A17 with the offset)
            if self.integrate == "command":
                # the integral action on the arm's sag: the position error is taken up
                # at K_e + sag_gain (see the module docstring)
                # ... and harder while an obstacle moves the arm (β of the last tick)
                k_sag = self.sag_gain + self.avoid_sag_gain * (1.0 - stack.last_beta)
                vel[:3] += k_sag * (np.asarray(sample.position) + offset_w - ee_meas)
            stack.pose.set_target(pin.SE3(R, np.asarray(sample.position)), vel)
            stack.pose.set_offset(offset_w)
            if scale <= 0.0 or (adm is not None and adm.status is ForceStatus.STALE):
                cmd_q, cmd_dq, ok = self._q_c.copy(), np.zeros_like(q), True   # hold still
                beta = stack.last_beta
                for lim in stack.limits:      # (the acceleration limit's previous command)
                    lim.command_sent(cmd_dq)
            else:
                free = stack.last_beta >= 1.0       # no obstacle within L_max last tick
                mode = self.posture_reference
                if mode == "track" and free and not self._free and self.posture_release > 0:
                    self._releasing = True           # the obstacle has gone: release
                if mode == "track" and free and self._releasing:
                    self._release_reference(q)
                elif mode == "track" and free or mode == "grasp" and k == 0 or \
                        mode == "hold" and not free and self._free:
                    stack.set_posture_reference(q)     # (A23): where recovery returns to
                elif mode == "hold" and free and not self._free:
                    stack.set_posture_reference(model.q_ref)
                self._free = free
                cmd = stack.step(q, pairs, q_ref=self._q_c)
                cmd_q, cmd_dq, ok, beta = cmd.q_target, cmd.q_dot, cmd.ok, cmd.beta
                if not cmd.ok:
                    log.messages.append(f"t={t:.2f}: {cmd.message}")
            robot.command(cmd_q, cmd_dq)
            self._q_c = np.asarray(cmd_q, dtype=float).copy()
            log.t.append(t)
            log.q.append(q.copy())
            log.q_cmd.append(cmd_q)
            log.ee.append(ee_meas)
            log.x_d.append(np.asarray(sample.position, dtype=float).copy())
            log.offset.append(offset_w)
            log.offset_n.append(offset_n)
            log.f_d.append(f_d)
            log.f_meas.append(f_meas)
            log.f_raw.append(ws.squeeze if ws is not None else float("nan"))
            log.f_t.append(ws.t if ws is not None else float("nan"))
            log.beta.append(beta)
            log.min_dist.append(min((p.distance for p in pairs), default=float("inf")))
            log.ok.append(ok)
            log.force_status.append(status)
            if on_tick is not None:
                on_tick(k, n)
            clock.sleep_until(t + self.dt)
        return log
