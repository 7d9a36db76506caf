"""The stages of one carry tick (NOTES §2-§3), in the order the loop runs them.

Each stage reads the :class:`~wbc.transport.tick.Tick` fields of the stages
before it and writes its own (:class:`wbc.transport.pipeline.Pipeline` runs
them; :class:`wbc.transport.loop.CarryController` wires them):

1. :class:`Sense` (``"sense"``): the joints, the integration base θ_c, the EE
   position, the latest F/T sample;
2. :class:`Obstacles` (``"obstacles"``): the closest robot-obstacle pairs and
   the pace the source allows (a stale camera slows the carry, at worst holds
   the arm still).  It comes before the targets because the stage's phase
   advances at that pace this tick;
3. :class:`Targets` (``"targets"``): the stage primitive's sample: the DMP
   target (position, velocity) and the expected squeeze, ramped in at the grasp;
4. :class:`Force` (``"force"``): the admittance (A14-A15) on the squeeze axis:
   the offset Δx of the EE target and its rate Δx'; a silent sensor holds the
   arm, then ends the run;
5. :class:`Solve` (``"stack"``): the EE target ``x^_d = x_d + Δx`` with the
   feed-forward ``x_d' + Δx'`` and the sag integral, the posture reference
   (:mod:`wbc.transport.posture`), and the stack's command (or the hold);
6. :class:`Send` (``"command"``): ``θ_d`` and ``q'`` to the robot;
7. :class:`Record` (``"log"``): the tick's row of the :class:`ControlLog`.

The loop's own docstring (:mod:`wbc.transport.loop`) says why each piece is
there, with the measurements.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
import pinocchio as pin

from wbc.control.admittance import AdmittanceController, ForceStatus
from wbc.control.oscillation import OscillationGuard
from wbc.control.phase_coupling import PartnerPacing
from wbc.control.servo_lead import SelfMotionLead
from wbc.control.wrench_gate import WrenchGate
from wbc.interface import ObstacleSource, RobotInterface
from wbc.profiles import min_jerk
from wbc.robot.model import RobotModel
from wbc.stack import Stack
from wbc.transport.posture import PosturePolicy, PostureReference
from wbc.transport.tick import ControlLog, Tick


class CarryStage(Protocol):
    """The stage primitive the loop follows (a Carry stage,
    :class:`wbc.learning.stage.StagePrimitive`, or the teacher's hand)."""

    #: the force DMP (None: not a Carry stage)
    force: Any

    def step(self, dt: float) -> Any:
        """Advance the phase by ``dt`` s; the targets
        (:class:`wbc.learning.stage.StageSample`: ``position`` m and ``velocity``
        m/s in the world, ``force`` N)."""
        ...


class Sense:
    """``"sense"``: read the robot.

    Writes ``q`` (the measured joints), ``dq`` (their velocities), ``ee`` (the EE position from the
    controller's model at ``q``), ``R`` (the EE orientation at the first tick,
    held through the carry: the paper keeps it constant), ``wrench`` (the latest
    F/T sample) and ``q_base``, θ_c: the previous command (``integrate="command"``),
    pulled back to the measured joints when they differ by more than ``resync``
    rad (the arm blocked or pushed: no wind-up), or the measured joints
    (``integrate="measured"``, the literal (A30), and the first tick).
    """

    name = "sense"

    def __init__(self, robot: RobotInterface, model: RobotModel, integrate: str = "command",
                 resync: float = 0.1, update: Callable[[np.ndarray], None] | None = None) -> None:
        self.robot = robot
        self.model = model
        #: the kinematics at q into ``model`` (``Stack.update``: the native tick reuses them)
        self.update = model.update if update is None else update
        self.integrate = integrate
        self.resync = float(resync)
        #: the EE orientation held through the carry (world, 3x3), from the first tick
        self.rotation: np.ndarray | None = None

    def __call__(self, tick: Tick) -> None:
        js = self.robot.joint_state()
        q = js.q
        tick.dq = js.dq
        prev = tick.q_prev
        if prev is None or self.integrate == "measured":
            tick.q_base = q.copy()
        elif np.abs(prev - q).max() > self.resync:
            tick.say(f"reference re-synchronised to the measured joints (off by "
                     f"{np.abs(prev - q).max():.3f} rad)")
            tick.q_base = q.copy()
        else:
            tick.q_base = prev
        tick.q = q
        model = self.model
        self.update(q)
        tick.ee = model.ee_pose().translation.copy()
        if self.rotation is None:
            self.rotation = model.ee_pose().rotation.copy()
        tick.R = self.rotation
        tick.wrench = self.robot.wrench()


class Obstacles:
    """``"obstacles"``: the closest pairs from the obstacle source at the
    measured joints, and its ``speed_scale`` as the tick's ``pace``; at pace 0
    (a camera silent too long, or no frame yet) the arm is held still."""

    name = "obstacles"

    def __init__(self, source: ObstacleSource) -> None:
        self.source = source
        self._pace = 1.0

    def __call__(self, tick: Tick) -> None:
        tick.pairs = self.source.pairs(tick.t, tick.q)
        tick.pace = float(self.source.speed_scale)
        if tick.pace <= 0.0:
            tick.hold = "the obstacle source sees nothing fresh"
        was, self._pace = self._pace, tick.pace
        if tick.pace <= 0.0 < was and tick.k > 0:
            tick.say("obstacle source silent (speed scale 0): holding the arm")
        elif tick.pace < 1.0 <= was and tick.k > 0:
            tick.say(f"obstacle source stale (speed scale {tick.pace:.2f}): slowing the carry")
        elif tick.pace >= 1.0 > was and tick.k > 0:
            tick.say("obstacle source fresh again: full pace")


class PartnerPace:
    """``"partner_pace"``: the pace scaled down while the partner holds the box
    back (:mod:`wbc.control.phase_coupling`): from the latest F/T sample (in
    the world with the held EE orientation ``R``) against the direction of the
    ``targets`` stage's last sample; only after the cue, when the phase moves.
    Says when it first slows the carry below half pace, and when it is back."""

    name = "partner_pace"

    def __init__(self, pacing: PartnerPacing, targets: Targets, dt: float) -> None:
        self.pacing = pacing
        self.targets = targets
        self.dt = float(dt)
        self._slow = False

    def __call__(self, tick: Tick) -> None:
        w = tick.wrench
        if w is None or tick.t < self.targets.start_time or tick.pace <= 0.0:
            return
        R = tick.R
        r = self.pacing.step(R @ np.asarray(w.force, dtype=float),
                             np.asarray(self.targets.last.velocity, dtype=float), R[:, 2],
                             self.dt)
        tick.pace *= r
        if not self._slow and r < 0.5:
            self._slow = True
            tick.say(f"partner holds the box back ({self.pacing.shear:.1f} N against the "
                     f"carry): the carry slowed to pace {r:.2f}")
        elif self._slow and r > 0.9:
            self._slow = False
            tick.say("partner caught up: the carry's pace is back")


class Targets:
    """``"targets"``: the stage primitive's sample.

    Before ``start_time`` (s, the lift cue) the stage holds its start (the grasp:
    its first sample, taken when this stage is made); after, its phase advances
    by ``pace dt`` a tick, and at pace 0 the last sample is held.  The expected
    squeeze ``f_d`` (N) is ramped in from zero over the first ``grasp_ramp`` s of
    the run (minimum jerk), so the pad squeezes in instead of striking the box.
    """

    name = "targets"

    def __init__(self, stage: CarryStage, dt: float, start_time: float = 1.0,
                 grasp_ramp: float = 0.5) -> None:
        self.stage = stage
        self.dt = float(dt)
        self.start_time = float(start_time)
        self.grasp_ramp = float(grasp_ramp)
        self.start = stage.step(0.0)         # the stage's start sample, held until the cue
        self.last = self.start

    def __call__(self, tick: Tick) -> None:
        if tick.t < self.start_time:
            sample, moving = self.start, False
        elif tick.pace <= 0.0:
            sample, moving = self.last, False
        else:
            self.last = sample = self.stage.step(self.dt * tick.pace)
            moving = True
        tick.sample, tick.moving = sample, moving
        f_d = float(sample.force)
        if self.grasp_ramp > 0 and tick.t - tick.t0 < self.grasp_ramp:
            f_d *= min_jerk((tick.t - tick.t0) / self.grasp_ramp)
        tick.f_d = f_d


class Force:
    """``"force"``: the admittance controller (A14-A15) on the squeeze axis.

    Feeds it the latest F/T sample (the force the robot exerts on the box, in
    the sensor frame) and steps it towards ``(0, 0, f_d)``: ``offset`` is its
    Δx and ``offset_rate`` its Δx' in the world (the force frame turned by
    ``R``).  Before the cue its force gain is scaled by ``grasp_gain`` and its
    integral is off (the box rests on its support, held there by friction: the
    stiffest thing the arm pushes against, where the carry's gain rings at
    10-12 Hz); the scale returns to 1 over ``grasp_release`` s after the cue
    (minimum jerk).  A stale sensor holds the arm; a silent one past the
    controller's ``stop_after`` ends the run.  Without an admittance controller
    (position control) the offset stays zero and ``force_status`` is ``"off"``.

    With a ``gate`` (:class:`wbc.control.wrench_gate.WrenchGate`, the loop's
    default) each new sample is judged before the admittance sees it: a
    non-finite or spiking one is rejected, treated as missing (it ages the
    sensor: stale, hold, stop) and said in the log; so is every change of the
    sensor's status (stale: holding; fresh again: resuming).

    With a ``guard`` (:class:`wbc.control.oscillation.OscillationGuard`, the
    loop's default) the gain scale is also multiplied by the guard's factor,
    lowered while the accepted samples' squeeze oscillates; said in the log.
    """

    name = "force"

    def __init__(self, admittance: AdmittanceController | None, dt: float,
                 start_time: float = 1.0, grasp_gain: float = 0.5,
                 grasp_release: float = 0.5, gate: WrenchGate | None = None,
                 guard: OscillationGuard | None = None) -> None:
        self.admittance = admittance
        self.guard = guard
        self.dt = float(dt)
        self.start_time = float(start_time)
        self.grasp_gain = float(grasp_gain)
        self.grasp_release = float(grasp_release)
        self.gate = gate
        self._rejected = 0
        self._seq: int | None = None
        self._status = ForceStatus.NO_SAMPLE

    def gain_scale(self, t: float) -> float:
        """The admittance's force-gain scale at ``t`` (s)."""
        g = self.grasp_gain
        return g + (1.0 - g) * (min_jerk((t - self.start_time) / self.grasp_release)
                                if self.grasp_release > 0 else float(t >= self.start_time))

    def __call__(self, tick: Tick) -> None:
        ws, adm, t = tick.wrench, self.admittance, tick.t
        if ws is not None:
            tick.f_meas = ws.squeeze
        if adm is None:
            return
        if ws is not None and ws.seq != self._seq:
            self._seq = ws.seq
            why = None if self.gate is None else self.gate.check(ws)
            if why is None:
                if self.gate is not None and self._rejected:
                    tick.say(f"F/T samples accepted again (seq {ws.seq}) after "
                             f"{self._rejected} rejected")
                self._rejected = 0
                adm.observe(ws.t, ws.seq, -np.asarray(ws.force))   # robot-on-box
                if self.guard is not None:
                    self.guard.observe(ws.squeeze)
            else:
                if not self._rejected:
                    tick.say(f"F/T sample seq {ws.seq} (t = {ws.t:.3f} s) rejected: {why}; "
                             "treated as missing")
                self._rejected += 1
        scale = self.gain_scale(t)
        if self.guard is not None:
            was = self.guard.acting
            scale *= self.guard.step(self.dt)
            if self.guard.acting and not was:
                tick.say(f"the squeeze oscillates (index {self.guard.index:.1f} N): force "
                         f"gain x {self.guard.gain:.2f} while it lasts")
        off = adm.step(t, self.dt, np.array([0.0, 0.0, tick.f_d]), scale,
                       integrate=t >= self.start_time)        # no integral on the stand
        R = tick.R
        tick.offset = R @ off
        tick.offset_n = float(off[2])
        tick.offset_rate = R @ adm.rate
        tick.force_status = adm.status.value
        if adm.force is not None:
            tick.f_meas = float(adm.force[2])
        if adm.status is ForceStatus.STOP:
            tick.stop = (f"force sensor silent for {adm.stop_after} s at t = {t:.2f} s "
                         "(no fresh, valid F/T sample)")
        elif adm.status is ForceStatus.STALE:
            tick.hold = "the force sensor is stale"
        if adm.status is not self._status:
            if adm.status is ForceStatus.STALE:
                tick.say(f"force sensor stale (no valid sample for {adm.stale_after} s): "
                         "holding the arm")
            elif adm.status is ForceStatus.OK and self._status is ForceStatus.STALE:
                tick.say("force sensor fresh again: resuming")
            self._status = adm.status


class Solve:
    """``"stack"``: the EE target, the posture reference and the stack's command.

    The pose task is given ``x^_d = x_d + Δx`` at the held orientation, each
    drifted by the separation supervisor's relaxation when it acts
    (``tick.relax_*``, :mod:`wbc.transport.relax`), with the
    feed-forward velocity ``pace x_d' + Δx'`` (A17 with the offset: the arm
    follows the offset without the pose task's ``1/K_e`` lag) plus, when the
    command is integrated (``integrate="command"``), the sag integral
    ``sag_gain e + avoid_sag_gain (1 - β) e_z ẑ`` on the EE position error
    ``e = x^_d - x`` (world, m; β of the last tick): the avoidance's extra gain
    acts on the vertical only, where the servos' sag under the box's weight
    moves as the avoidance changes the posture.  On a hold tick the command is
    θ_c with zero velocity, or, with a joint acceleration limit, a stop
    decelerating within it from θ_c
    (:meth:`wbc.stack.Stack.stop_command`; also reported to the limits as the
    command sent); otherwise the posture
    policy sets the posture reference and the stack is solved at the measured
    joints, integrated from θ_c (an unsolved tick holds position and says why).
    The stage turns the solver's diagnostics on and gives the first level's
    residual ``|A q' - b|`` as ``tick.residual`` (the EE pose task's: where it is
    not 0 the command does not realise the pose task, e.g. a bound that the task
    cannot meet within; docs/transport.md, "Session 13").
    """

    name = "stack"

    def __init__(self, stack: Stack, pose: Any, posture: PosturePolicy,
                 posture_ref: PostureReference | None, integrate: str = "command",
                 sag_gain: float = 5.0, avoid_sag_gain: float = 0.0) -> None:
        self.stack = stack
        self.pose = pose
        self.posture = posture
        self.posture_ref = posture_ref
        self.integrate = integrate
        self.sag_gain = float(sag_gain)
        self.avoid_sag_gain = float(avoid_sag_gain)
        self._stopping = False   # a hold tick is decelerating (stop_command)
        solver = getattr(stack, "solver", None)
        #: the solver whose diagnostics give tick.residual (None: it has none)
        self._diagnosed = solver if hasattr(solver, "diagnostics") else None
        if self._diagnosed is not None:
            self._diagnosed.diagnostics = True

    def sag(self) -> np.ndarray:
        """The sag integral's gains this tick (1/s) on the world's x, y and z:
        higher on z while an obstacle moves the arm (β of the last tick).  Not
        in the horizontal: the partner leads the carry in the horizontal plane
        and yields to the robot's resistance with a delay (docs/world.md, "Held
        back"); a raised integral there rang with them (docs/transport.md)."""
        g = np.full(3, self.sag_gain)
        g[2] += self.avoid_sag_gain * (1.0 - self.stack.last_beta)
        return g

    def target_velocity(self, tick: Tick) -> np.ndarray:
        """The pose task's feed-forward velocity (6, m/s and rad/s, world)."""
        sample = tick.sample
        vel = np.zeros(6)
        if tick.moving:
            vel[:3] = np.asarray(sample.velocity) * tick.pace
        vel[:3] += tick.offset_rate                # x^_d' = x_d' + Δx' (A17 with the offset)
        vel += tick.relax_rate                     # the supervisor's drift (its rate)
        if self.integrate == "command":
            vel[:3] += self.sag() * (np.asarray(sample.position) + tick.relax_translation
                                     + tick.offset - tick.ee)
        return vel

    def __call__(self, tick: Tick) -> None:
        stack = self.stack
        self.pose.set_target(pin.SE3(tick.relax_rotation @ tick.R,
                                     np.asarray(tick.sample.position) + tick.relax_translation),
                             self.target_velocity(tick))
        self.pose.set_offset(tick.offset)
        if tick.hold is not None:
            # the safe stop (Stack.stop_command): q' = 0 at θ_c, or decelerating
            # within the joint acceleration limit when the stack has one
            qd, how = stack.stop_command(tick.q_base)
            tick.q_cmd = tick.q_base.copy() if not qd.any() else \
                stack.robot.integrate(tick.q_base, qd * stack.dt)
            tick.dq_cmd, tick.ok = qd, True
            tick.beta = stack.last_beta
            for lim in stack.limits:      # (the acceleration limit's previous command)
                lim.command_sent(tick.dq_cmd)
            if qd.any() and not self._stopping:   # (said once per stop)
                tick.say(f"hold ({tick.hold}): {how}")
            self._stopping = bool(qd.any())
            return
        self._stopping = False
        if self.posture_ref is not None:
            free = stack.last_beta >= 1.0     # no obstacle within L_max last tick
            self.posture.update(tick.k, tick.q, free, self.posture_ref)
        cmd = stack.step(tick.q, tick.pairs, q_ref=tick.q_base)
        tick.q_cmd, tick.dq_cmd, tick.ok, tick.beta = cmd.q_target, cmd.q_dot, cmd.ok, cmd.beta
        info = getattr(self._diagnosed, "info", None)
        if cmd.ok and info is not None and info.residuals:
            tick.residual = float(info.residuals[0])
        if not cmd.ok:
            tick.say(cmd.message)


class Send:
    """``"command"``: send ``θ_d`` with ``q'`` as velocity feed-forward; ``θ_d``
    is the next tick's θ_c (``integrate="command"``).  With a ``lead``
    (:class:`wbc.control.servo_lead.SelfMotionLead`) the servos get ``θ_d`` plus
    the self-motion's acceleration feed-forward; the lead is not carried into
    the next tick's θ_c.

    The safe stop (:meth:`stop`) commands the measured joints, reached from the
    last command sent no faster than the joints' velocity limits ``v_max``
    (rad/s) allow in one period ``dt`` (s), when both are given."""

    name = "command"

    def __init__(self, robot: RobotInterface, v_max: np.ndarray | None = None,
                 dt: float | None = None, lead: SelfMotionLead | None = None) -> None:
        self.robot = robot
        self.v_max = None if v_max is None else np.asarray(v_max, dtype=float)
        self.dt = dt
        self.lead = lead
        #: the safe stop's command (rad), once sent
        self.stopped_at: np.ndarray | None = None

    def __call__(self, tick: Tick) -> None:
        q_cmd = np.asarray(tick.q_cmd, dtype=float)
        if self.lead is not None and tick.ok:
            # (the avoidance's self-motion: weighted by the repulsion's 1 - β, A29)
            lead = self.lead(tick.q, q_cmd, tick.dq_cmd, 1.0 - float(tick.beta))
            self.robot.command(q_cmd + lead, tick.dq_cmd)
        else:
            if self.lead is not None:
                self.lead.reset()
            self.robot.command(q_cmd, tick.dq_cmd)
        tick.q_sent = q_cmd.copy()

    def stop(self, tick: Tick) -> np.ndarray:
        """The safe stop: hold the measured joints (a step from the last command
        within the velocity limits); returns what was sent."""
        q = np.asarray(tick.q, dtype=float)
        prev = tick.q_prev
        if prev is not None and not np.all(np.isfinite(q)):
            q = np.asarray(prev, dtype=float)        # broken encoders: hold the last command
        elif (prev is not None and self.v_max is not None and self.dt is not None
                and np.all(np.isfinite(prev))):
            step = self.v_max * self.dt
            q = prev + np.clip(q - prev, -step, step)
        if self.lead is not None:
            self.lead.reset()
        self.robot.command(q)
        self.stopped_at = q.copy()
        return q


class Record:
    """``"log"``: the tick's row of the :class:`ControlLog`, and its messages."""

    name = "log"

    def __init__(self, log: ControlLog) -> None:
        self.log = log

    def __call__(self, tick: Tick) -> None:
        log, ws = self.log, tick.wrench
        log.messages.extend(tick.messages)
        log.t.append(tick.t)
        log.q.append(tick.q.copy())
        log.q_cmd.append(tick.q_cmd)
        log.ee.append(tick.ee)
        log.x_d.append(np.asarray(tick.sample.position, dtype=float).copy())
        log.offset.append(tick.offset)
        log.offset_n.append(tick.offset_n)
        log.f_d.append(tick.f_d)
        log.f_meas.append(tick.f_meas)
        log.f_raw.append(ws.squeeze if ws is not None else float("nan"))
        log.f_t.append(ws.t if ws is not None else float("nan"))
        log.beta.append(tick.beta)
        log.min_dist.append(min((p.distance for p in tick.pairs), default=float("inf")))
        log.ok.append(tick.ok)
        log.force_status.append(tick.force_status)
        log.residual.append(tick.residual)
        log.pace.append(tick.pace)
        log.separation.append(tick.separation or "")
        log.protective.append(tick.protective)
        log.relax.append(tick.relax)

    def stopped(self, tick: Tick) -> None:
        """The run ended early at ``tick``: why, and the tick's messages (no row)."""
        self.log.messages.extend(tick.messages)
        self.log.stopped = tick.stop
