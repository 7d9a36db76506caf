"""Schema of the carry loop's settings (:class:`wbc.transport.loop.CarryController`).

What the loop does with each (docs/transport.md, "The control loop"; the
module docstring of :mod:`wbc.transport.loop`): SI units, times in s from the
robot clock's start, gains in 1/s.  The defaults are the carry's, as the
paper's experiments run it (``wbc experiment``, ``wbc run``); the teacher's
hand in :func:`wbc.transport.teach.teach_carry` runs the loop with
:data:`TEACHING_SAG_GAIN` and no avoidance gain instead.

Load one from YAML or a mapping with :func:`load_carry_config`: a bad value is
a :class:`wbc.errors.ConfigError` naming the file, the field and the value
(:mod:`wbc.config.loader`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field, model_validator

from wbc.config.base import FieldError, Strict
from wbc.config.loader import load_model
from wbc.config.separation import SeparationConfig

#: 1/s, the carry's integral gain on the EE position error, on top of the pose
#: task's K_e = 5 (the stack's): the load the servos give way to changes as the
#: avoidance and the partner move the arm; at 5 1/s the EE trailed that change by
#: 4.5-5.5 mm (obstacle, partners 2 and 4), at 10 1/s by 3.6-4.6 mm, and
#: force-control's worst error fell from 1.95 to 1.52 N (docs/transport.md)
SAG_GAIN = 10.0
#: 1/s, how much the integral gain rises while an obstacle moves the arm (times
#: 1 - β): the avoidance's null-space motion changes the servos' load; partner
#: 2's EE trailed it by 4.7 / 5.1 mm (obstacle / obstacle --perception, with the
#: F/T sensor's 10 ms window), at 10 by 3.8 / 4.0 mm.  Not in free space: 15 1/s
#: on every tick put generalize's partner 1 at 1.63 / 1.87 N (teachings 0 / 1;
#: docs/transport.md).  On the vertical only (session 10): across it, with the
#: partner who is held back by a robot that resists, the raised integral rang
#: with their delayed yield along the carry (obstacle partner 79: the EE +-12 mm
#: at 2.3 Hz, 4.2 N; vertical only: 5.3 mm, 1.5 N)
AVOID_SAG_GAIN = 10.0
#: 1/s, the integral gain of the teacher's hand (the demonstrations were recorded
#: with it; no avoidance gain: teaching happens in free space)
TEACHING_SAG_GAIN = 5.0

PositiveFloat = Annotated[float, Field(gt=0.0)]
NonNegative = Annotated[float, Field(ge=0.0)]
#: the posture-reference policies (:mod:`wbc.transport.posture`)
PostureReferenceName = Literal["track", "hold", "grasp", "model"]


Fraction = Annotated[float, Field(gt=0.0, lt=1.0)]


class MonitorConfig(Strict):
    """The loop's fault monitors (:mod:`wbc.transport.monitors`,
    :mod:`wbc.control.wrench_gate`; docs/transport.md, "Faults inside the
    loop"): what each one detects from the sensors alone, in SI units."""

    model_config = ConfigDict(frozen=True)

    #: the monitors on (off: the loop as before them, no gate, no checks)
    enabled: bool = True
    #: N, the F/T gate: a sample whose force differs from the last accepted one by
    #: more than this is rejected as a spike (treated as missing) ...
    spike_jump: PositiveFloat = 15.0
    #: ... unless it is the ``spike_confirm``-th in a row of rejected samples that
    #: agree with each other (within spike_jump): then the level really changed
    spike_confirm: Annotated[int, Field(ge=2, le=50)] = 4
    #: the load is lost (the partner let go, the box slipped out) when, after the
    #: cue, the filtered squeeze stays below this fraction of the expected one ...
    load_fraction: Fraction = 0.3
    #: s, ... for this long ...
    load_time: PositiveFloat = 0.15
    #: N, ... while the expected squeeze is at least this
    load_min_force: PositiveFloat = 2.0
    #: rad, a servo fault: a joint more than this from the command integrated from
    #: the controller's own increments (the carries: at most 0.068 rad, e0 sagging
    #: under generalize's 2 kg box) holds the arm ...
    servo_error: PositiveFloat = 0.12
    #: s, ... for this long: the arm stops, naming the joint
    servo_time: PositiveFloat = 0.2


class OscillationConfig(Strict):
    """The squeeze's oscillation guard (:mod:`wbc.control.oscillation`, inside
    the ``force`` stage): the admittance's force gain lowered while the F/T
    squeeze oscillates (docs/transport.md, "Session 11")."""

    model_config = ConfigDict(frozen=True)

    #: the guard on (with force control only)
    enabled: bool = True
    #: F/T samples in the index (the mean |second difference| of the squeeze)
    window: Annotated[int, Field(ge=3, le=50)] = 4
    #: N, the index above which the gain is lowered (to index / I) ...
    index: PositiveFloat = 3.0
    #: ... but not below this factor ...
    floor: Annotated[float, Field(gt=0.0, le=1.0)] = 0.5
    #: s, ... and it returns to 1 with this time constant
    release: PositiveFloat = 1.0


class PacingConfig(Strict):
    """The partner's pace (:mod:`wbc.control.phase_coupling`; a stage
    ``partner_pace`` before ``targets``, with force control only): the shared
    phase slows while the F/T feels the partner hold the box back along the
    carry (docs/transport.md, "Session 12")."""

    model_config = ConfigDict(frozen=True)

    #: the stage on (with force control only)
    enabled: bool = True
    #: N, the shear against the carry the pace ignores (a partner following
    #: with their reaction delay) ...
    deadband: NonNegative = 1.5
    #: N, ... and the shear beyond it at which the pace halves
    shear_scale: PositiveFloat = 3.0
    #: s, the pace factor's first-order filter
    time_constant: NonNegative = 0.1


class LiftConfig(Strict):
    """The lift-off's vertical compliance (:mod:`wbc.transport.lift`, a stage
    ``lift`` after ``force``; docs/transport.md, "The lift-off's vertical
    compliance"): the pad compliant along world z before the lift-off, driven by
    the F/T's vertical force (its reference 0 N: the grasp's push-down let go).
    Times in s relative to the lift cue, SI units."""

    model_config = ConfigDict(frozen=True)

    #: run the stage (with force control only); on by default since the partner is
    #: held back by a robot that resists (session 9): over partners 1-64 and 65-128
    #: it takes generalize's p95 and worst down (2.88 / 13.48 -> 2.19 / 2.65 N and
    #: 3.88 / 7.93 -> 2.28 / 5.35 N) and force-control's too, but partner 2 of Fig.
    #: C1 from 1.00 to 2.20 N (docs/transport.md, "Over 64 partners")
    enabled: bool = True
    #: s, when it starts, relative to the cue (< 0: during the grasp)
    start: Annotated[float, Field(allow_inf_nan=False)] = -0.5
    #: s, how long it is fully on (0.5: until the cue; 1.1, through the lift-off, did
    #: worse on the held-out partners: docs/transport.md) ...
    hold: NonNegative = 0.5
    #: s, ... and how long it fades out over (minimum jerk)
    release: NonNegative = 0.5
    #: 1/s^2, the spring back to the DMP's height (K_p / K_f: 100 N/m)
    K_p: NonNegative = 50.0
    #: 1/s, the damping (K_v / K_f: 50 N s/m)
    K_v: NonNegative = 25.0
    #: m/(N s^2), the force gain (a virtual mass of 1 / K_f = 2 kg)
    K_f: NonNegative = 0.5
    #: N, the vertical load the pad is taken to (> 0 up; None: the load at the start)
    reference: Annotated[float, Field(allow_inf_nan=False)] | None = 0.0
    #: s, how long the reference takes from the load at the start to ``reference``
    #: (minimum jerk; 0, a step, jolted the box at the grasp: the squeeze 5.4 N off
    #: and the box 1 mm up for partner 2)
    ref_ramp: NonNegative = 0.3
    #: Hz, the vertical force's low-pass cutoff (5: at 20 Hz, the squeeze's, it follows
    #: the stand's flicker as the box pivots on its edge; docs/transport.md)
    filter_hz: PositiveFloat = 5.0
    #: m, bound on the vertical offset
    max_offset: PositiveFloat = 0.02
    #: m/s, bound on its rate
    max_rate: PositiveFloat = 0.1
    #: s, a sample older than this holds the offset
    stale_after: PositiveFloat = 0.1


class CarryConfig(Strict):
    """The carry loop's settings; immutable once made (see the module docstring)."""

    model_config = ConfigDict(frozen=True)

    #: Hz, the control rate (Baxter's 100 Hz); the stack's dt becomes 1 / rate
    rate: PositiveFloat = 100.0
    #: s, the lift cue: the stage holds its start (the grasp) until then
    start_time: NonNegative = 1.0
    #: what the command θ_d = θ + q' dt is integrated from: ``"command"`` the
    #: previous command (integral action on the servos' lag and sag), ``"measured"``
    #: the measured joints (the literal A30)
    integrate: Literal["command", "measured"] = "command"
    #: rad, the integrated command is pulled back to the measured joints when they
    #: differ by more than this (the arm blocked or pushed): no wind-up.  Above the
    #: servo monitor's ``monitors.servo_error`` (0.12 rad), which holds the arm first
    #: (a re-synchronisation steps the command by this much in one tick); 0.1 rad
    #: before the monitors (the carries never come within 0.06 rad of either:
    #: docs/transport.md, "Faults inside the loop")
    resync: PositiveFloat = 0.15
    #: 1/s, the integral gain on the EE position error (``integrate="command"``)
    sag_gain: NonNegative = SAG_GAIN
    #: 1/s, added to ``sag_gain`` on the vertical, times 1 - β (β of the last tick)
    avoid_sag_gain: NonNegative = AVOID_SAG_GAIN
    #: send the self-motion's acceleration feed-forward with the command, when the
    #: robot description gives its servos' ``position_gains``
    #: (:mod:`wbc.control.servo_lead`)
    servo_lead: bool = True
    #: s, the expected squeeze is ramped in from zero over this (minimum jerk)
    grasp_ramp: NonNegative = 0.5
    #: the admittance's force gain is scaled by this before the cue (the box rests
    #: on its support: the stiffest thing the arm pushes against) ...
    grasp_gain: Annotated[float, Field(gt=0.0, le=1.0)] = 0.5
    #: s, ... and back to 1 over this after the cue (minimum jerk; 0: at the cue)
    grasp_release: NonNegative = 0.5
    #: the posture task's reference (A22-A23): ``"track"`` the measured posture in
    #: free space, held while an obstacle is within L_max, then released;
    #: ``"hold"`` the robot's reference posture in free space, the posture at the
    #: obstacle's arrival while one is near; ``"grasp"`` the posture at the first
    #: tick; ``"model"`` the stack's own reference (:mod:`wbc.transport.posture`)
    posture_reference: PostureReferenceName = "track"
    #: s, ``"track"``: when the obstacle has gone the held reference is released
    #: towards the measured posture with this time constant (0: snapped to it)
    posture_release: NonNegative = 0.5
    #: the name of the stack's pose task the loop gives the EE target to (A17)
    pose_task: Annotated[str, Field(min_length=1)] = "pose"
    #: the name of the stack's posture task whose reference the policy sets
    posture_task: Annotated[str, Field(min_length=1)] = "posture"
    #: the separation supervisor (ISO/TS 15066 speed and separation monitoring,
    #: :mod:`wbc.transport.supervisor`): a stage ``separation`` after ``obstacles``
    separation: SeparationConfig = Field(default_factory=SeparationConfig)
    #: the fault monitors' thresholds (:class:`MonitorConfig`)
    monitors: MonitorConfig = Field(default_factory=MonitorConfig)
    #: the lift-off's vertical compliance (:class:`LiftConfig`): a stage ``lift``
    #: after ``force``, with force control only
    lift: LiftConfig = Field(default_factory=LiftConfig)
    #: the squeeze's oscillation guard (:class:`OscillationConfig`)
    oscillation: OscillationConfig = Field(default_factory=OscillationConfig)
    #: the partner's pace (:class:`PacingConfig`): a stage ``partner_pace``
    #: before ``targets``, with force control only
    pacing: PacingConfig = Field(default_factory=PacingConfig)

    @model_validator(mode="after")
    def _servo_below_resync(self) -> CarryConfig:
        if self.monitors.enabled and not self.monitors.servo_error < self.resync:
            raise FieldError(f"the servo monitor's threshold must be below resync "
                             f"({self.resync:g} rad): the loop re-synchronises its command "
                             "first otherwise", ("monitors", "servo_error"),
                             self.monitors.servo_error)
        return self


def load_carry_config(data: CarryConfig | Mapping[str, Any] | str | Path | None = None,
                      file: str | Path | None = None) -> CarryConfig:
    """A :class:`CarryConfig` from a YAML file, a mapping of its fields (errors
    name ``file`` if given) or a config (returned as is); None: the defaults."""
    if isinstance(data, CarryConfig):
        return data
    if data is None:
        return CarryConfig()
    if isinstance(data, Mapping):
        data = dict(data)
    return load_model(CarryConfig, data, file=file)
