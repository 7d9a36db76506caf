"""The control loop of the carry (NOTES §2-§3, the paper's Fig. B1 reproduction).

Every tick (100 Hz by default, Baxter's), :class:`CarryController` runs its
:attr:`~CarryController.pipeline` of named stages (:mod:`wbc.transport.stages`)
on one :class:`~wbc.transport.tick.Tick`:

1. ``sense``: the sensors, through :class:`wbc.interface.RobotInterface`: joint
   state, the latest F/T sample (50 Hz; held between samples);
2. ``obstacles``: the closest robot-obstacle pairs from its
   :class:`~wbc.interface.ObstacleSource`, and the pace it allows (a stale
   camera slows the stage down, and at worst holds the arm still); then
   ``separation``, the separation supervisor (:mod:`wbc.transport.supervisor`,
   with a repulsion): an obstacle inside ``L_min`` slows the phase, then holds
   it, while the repulsion pushes the arm away (or ISO/TS 15066's speed and
   separation monitoring, ``separation.speed_monitoring: iso``); then, with
   force control, ``partner_pace``: the pace scaled down while the F/T feels
   the partner hold the box back along the carry (phase stopping,
   :mod:`wbc.control.phase_coupling`);
3. ``targets``: the stage primitive's step at that pace: the DMP target
   position and velocity (world) and the expected squeeze force (N), on one
   phase; before the cue the expected force is ramped in from zero over
   ``grasp_ramp`` s (minimum jerk) so the pad squeezes in instead of striking
   the box;
4. ``force``: the admittance controller (A14-A15) on the squeeze axis, turning
   the force error into the offset ``Δx`` of the EE target (world) and its
   rate ``Δx'``; its force gain is scaled by ``grasp_gain`` before the cue: the
   box resting on its support is held there by friction, the stiffest thing
   the arm pushes against (its own compliance, ~1.8 kN/m, with the pose task's
   integral action in series), where the carry's gain rings at 10-12 Hz; the
   gain returns to the carry's over ``grasp_release`` s after the cue;
5. ``stack``: solves the stack (EE pose at ``x^_d = x_d + Δx`` with the
   feed-forward ``x^_d' = x_d' + Δx'``, so the arm follows the offset without
   the pose task's ``1/K_e`` lag; repulsion and posture blended by β, the
   posture reference chosen by a policy, :mod:`wbc.transport.posture`);
6. ``command``: sends ``θ_d = θ + q' dt`` (A30) with ``q'`` as velocity
   feed-forward;
7. ``log``: one row of the :class:`~wbc.transport.tick.ControlLog`;

then tells its observers (:class:`LoopObserver`: a live view, a recorder, a
progress bar).  Its settings are a :class:`wbc.config.carry.CarryConfig`.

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
task's ``K_e`` (5 1/s, the stack's) plus ``sag_gain`` on the EE position
error, added to the target's feed-forward velocity: at 5 1/s alone the sag
under the box's weight as it is lifted, and the change of sag as an avoidance
moves the arm, left 6-10 mm of EE deviation for ~0.5 s; at 10 1/s (the
carry's) it stays under 5 mm.  ``avoid_sag_gain`` raises its vertical while
an obstacle is near, by ``avoid_sag_gain (1 - β)``: as the avoidance's
null-space motion slows after the closest approach the servos (e0 24-38 mrad
off its command, s0 up to 17 mrad) change the EE's sag under the box, and a
gain that high in free space would stiffen the lift-off instead; in the
horizontal, where the partner leads and yields with a delay, it rang with
them (docs/transport.md).

The EE orientation is held at the grasp orientation (the paper keeps it
constant).  Before ``start_time`` the stage holds its start (the grasp); after
it ends, its goal.  A tick that the stack cannot solve holds position (the
stack's safe command); a force sensor that stops sending makes the loop hold
the arm still and, past the admittance controller's ``stop_after``, end the run
(``ControlLog.stopped``).  Every signal is logged (:class:`ControlLog`).

Faults.  Unless ``monitors.enabled`` is false (:class:`wbc.config.carry.MonitorConfig`),
the fault monitors of :mod:`wbc.transport.monitors` are stages of the pipeline
too (``servo``, ``load``, ``guard``) and the ``force`` stage
gates the F/T samples (:mod:`wbc.control.wrench_gate`): a servo that does not
follow, the partner letting go, a NaN or spiking
F/T sample, a non-finite command are each detected from the sensors, answered
(hold, slow, stop) and said in the log (docs/transport.md, "Faults inside the
loop").  The safe stop commands the measured joints, reached from the last
command within the velocity limits.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from wbc.config.carry import CarryConfig, load_carry_config
from wbc.control.admittance import AdmittanceController
from wbc.control.oscillation import oscillation_guard
from wbc.control.phase_coupling import PartnerPacing
from wbc.control.servo_lead import SelfMotionLead
from wbc.control.wrench_gate import WrenchGate
from wbc.errors import ConfigError
from wbc.interface import ObstacleSource, RobotInterface
from wbc.robot.capsules import ClosestPair
from wbc.stack import Stack
from wbc.transport.lift import VerticalCompliance
from wbc.transport.monitors import add_monitors
from wbc.transport.pipeline import Pipeline
from wbc.transport.posture import TaskReference, posture_policy
from wbc.transport.stages import (
    CarryStage,
    Force,
    Obstacles,
    PartnerPace,
    Record,
    Send,
    Sense,
    Solve,
    Targets,
)
from wbc.transport.supervisor import SeparationSupervisor
from wbc.transport.tick import ControlLog, Tick

__all__ = ["CarryController", "ControlLog", "LoopObserver", "NoObstacles", "ObstacleSource",
           "Observer", "Tick"]


class NoObstacles:
    """An obstacle source that never sees anything (and never slows the carry)."""

    speed_scale = 1.0

    def pairs(self, t: float, q: np.ndarray) -> tuple[ClosestPair, ...]:
        return ()


@runtime_checkable
class LoopObserver(Protocol):
    """What watches a carry (a live view, a recorder, a progress bar): told when
    a run starts, after every tick's log row, and when the run ends (also after
    a stop).  It may read the controller (its log, its obstacle source) but
    changes nothing; :class:`Observer` is a base with nothing to do."""

    def run_started(self, ctrl: CarryController, n: int) -> None:
        """A run of ``n`` ticks starts."""
        ...

    def tick_done(self, ctrl: CarryController, tick: Tick) -> None:
        """``tick`` (``tick.k`` of ``tick.n``) was sent and logged."""
        ...

    def run_ended(self, ctrl: CarryController) -> None:
        """The run ended (``ctrl.log.stopped`` says if it stopped early)."""
        ...


class Observer:
    """A :class:`LoopObserver` that does nothing: subclass it and override what
    you need."""

    def run_started(self, ctrl: CarryController, n: int) -> None:
        return None

    def tick_done(self, ctrl: CarryController, tick: Tick) -> None:
        return None

    def run_ended(self, ctrl: CarryController) -> None:
        return None


def _task_names(stack: Stack) -> list[str]:
    return [t.name for t in stack.tasks]


class CarryController:
    """The carry controller; see the module docstring.

    Args:
        robot: the robot (simulated or real).
        stack: the task stack (``tasks/carry.yaml`` in the experiments, the paper's
            ``tasks/avoid.yaml`` with the carry's repulsion and an acceleration
            limit); its robot model is the controller's own kinematics.  Its pose
            task (``config.pose_task``) tracks the stage; the reference of its
            posture task (``config.posture_task``) is set by the policy
            ``config.posture_reference``.
        stage: a Carry stage primitive (x, y, z and the squeeze force).
        config: the loop's settings (:class:`~wbc.config.carry.CarryConfig`, a
            mapping of its fields, or a YAML file); default: the carry's.
        admittance: the force controller, or None for position control only.
        obstacles: where obstacle pairs come from (default: none).
        observers: what watches the runs (:class:`LoopObserver`; more with
            :meth:`observe`).

    Attributes:
        pipeline: the tick's stages by name (``sense``, ``obstacles``, ``targets``,
            ``force``, ``stack``, ``command``, ``log``); insert one with
            ``pipeline.insert(stage, after="obstacles")`` (docs/transport.md).
        log: the :class:`ControlLog` of every run so far.
        obstacles: the obstacle source (what the ``obstacles`` stage reads).
        command, record: the ``command`` and ``log`` stages (the loop's safe stop
            uses them).
    """

    def __init__(self, robot: RobotInterface, stack: Stack, stage: CarryStage,
                 config: CarryConfig | Mapping[str, Any] | str | Path | None = None, *,
                 admittance: AdmittanceController | None = None,
                 obstacles: ObstacleSource | None = None,
                 observers: Iterable[LoopObserver] = ()) -> None:
        cfg = self.config = load_carry_config(config)
        if stage.force is None:
            raise ValueError("the carry controller needs a Carry stage (with a force DMP)")
        pose = stack.find(cfg.pose_task)
        if pose is None or not callable(getattr(pose, "set_offset", None)):
            raise ConfigError(f"the stack has no pose task of that name to track the DMP with "
                              f"(its tasks: {', '.join(_task_names(stack))})",
                              field="pose_task", value=cfg.pose_task)
        posture = stack.find(cfg.posture_task)
        if posture is None and cfg.posture_reference != "model":
            raise ConfigError(f"the stack has no task of that name for posture_reference "
                              f"{cfg.posture_reference!r} (its tasks: "
                              f"{', '.join(_task_names(stack))}); posture_reference 'model' "
                              "leaves the posture alone", field="posture_task",
                              value=cfg.posture_task)
        source = NoObstacles() if obstacles is None else obstacles
        if not isinstance(source, ObstacleSource):
            raise TypeError(f"obstacles: {source!r} is not an ObstacleSource "
                            "(wbc.interface): it needs pairs(t, q) and speed_scale")
        names = tuple(robot.joint_names)
        if names != tuple(stack.robot.joint_names):
            raise ValueError(f"robot joints {names} differ from the model's "
                             f"{tuple(stack.robot.joint_names)}")
        self.robot = robot
        self.stack = stack
        self.model = stack.robot
        self.stage = stage
        self.admittance = admittance
        self.obstacles = source
        self.dt = 1.0 / cfg.rate
        self.stack.set_dt(self.dt)
        self.log = ControlLog()
        self.observers: list[LoopObserver] = []
        for obs in observers:
            self.observe(obs)
        self._q_prev: np.ndarray | None = None     # θ_c carried from tick to tick
        policy = posture_policy(cfg.posture_reference, cfg.posture_release, self.dt,
                                self.model.q_ref)
        gains = self.model.config.position_gains
        lead = (SelfMotionLead(self.model, gains, self.dt, getattr(pose, "frame_id", None),
                               say=self.log.messages.append)
                if cfg.servo_lead and gains else None)
        self.command = Send(robot, self.model.limits.v_max, self.dt, lead)
        self.record = Record(self.log)
        rep = stack.repulsion
        #: the separation supervisor (None when ``config.separation.enabled`` is off,
        #: or with the distance rule and no repulsion to take L_min from)
        sep = cfg.separation
        self.supervisor = (SeparationSupervisor(self.model, sep, self.dt,
                                                rep.L_min if rep is not None else 0.1,
                                                rep, getattr(pose, "frame_id", None))
                           if sep.enabled and (rep is not None or sep.speed_monitoring == "iso")
                           else None)
        mon = cfg.monitors
        gate = WrenchGate(mon.spike_jump, mon.spike_confirm) if mon.enabled else None
        self.pipeline = Pipeline([
            Sense(robot, self.model, cfg.integrate, cfg.resync, update=stack.update),
            Obstacles(source),
            *([self.supervisor] if self.supervisor is not None else []),
            Targets(stage, self.dt, cfg.start_time, cfg.grasp_ramp),
            Force(admittance, self.dt, cfg.start_time, cfg.grasp_gain, cfg.grasp_release,
                  gate=gate, guard=oscillation_guard(cfg.oscillation)),
            Solve(stack, pose, policy, None if posture is None else TaskReference(posture),
                  cfg.integrate, cfg.sag_gain, cfg.avoid_sag_gain),
            self.command,
            self.record,
        ])
        if cfg.pacing.enabled and admittance is not None:   # wbc/control/phase_coupling.py
            p = cfg.pacing
            pacing = PartnerPacing(p.shear_scale, p.time_constant, p.deadband)
            self.pipeline.insert(PartnerPace(pacing, self.pipeline["targets"], self.dt),
                                 before="targets")
        if cfg.lift.enabled and admittance is not None:   # wbc/transport/lift.py
            self.pipeline.insert(VerticalCompliance.from_config(cfg.lift, self.dt,
                                                                cfg.start_time), after="force")
        if mon.enabled:       # the fault monitors (wbc/transport/monitors.py)
            add_monitors(self.pipeline, mon, self.model, self.dt, cfg.start_time)

    def observe(self, observer: LoopObserver) -> LoopObserver:
        """Add an observer of the runs (told in the order added); returns it."""
        if not isinstance(observer, LoopObserver):
            raise TypeError(f"{observer!r} is not a LoopObserver: it needs run_started, "
                            "tick_done and run_ended (wbc.transport.loop.Observer has them)")
        self.observers.append(observer)
        return observer

    def run(self, duration: float) -> ControlLog:
        """Run for ``duration`` s of robot time; returns the log (module docstring)."""
        clock = self.robot.clock
        t0 = clock.now()
        n = int(round(duration / self.dt))
        for obs in self.observers:
            obs.run_started(self, n)
        try:
            for k in range(n):
                tick = Tick(k, n, t0 + k * self.dt, t0, self._q_prev)
                self.pipeline(tick)   # sense, obstacles, targets, force, stack, command, log
                if tick.stop is not None:          # the safe stop: hold the measured joints
                    self._q_prev = self.command.stop(tick)
                    self.record.stopped(tick)
                    break
                self._q_prev = tick.q_sent
                for obs in self.observers:
                    obs.tick_done(self, tick)
                clock.sleep_until(tick.t + self.dt)
        finally:
            for obs in self.observers:
                obs.run_ended(self)
        return self.log
