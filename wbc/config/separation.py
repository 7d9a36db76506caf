"""Schema of the separation supervisor's settings (:mod:`wbc.transport.supervisor`).

ISO/TS 15066:2016 §5.5.4 (speed and separation monitoring): the robot keeps at
least the *protective separation distance*

    S_p = S_h + S_r + S_s + C + Z_d + Z_r                               (ISO/TS 15066, (1))
    S_h = v_h (T_r + T_s)      the person's approach while the robot reacts and stops
    S_r = v_r T_r              the robot's approach while it reacts
    S_s = v_r T_s / 2          the robot's approach while it stops (constant deceleration)

from the person, where ``v_h`` is the person's speed towards the robot and
``v_r`` the robot's towards the person (m/s), ``T_r`` the reaction time (the
sensor's latency plus processing plus a control period, s), ``T_s`` the
stopping time (s), ``C`` the intrusion distance (m; 0: the camera sees the
person's body itself, not a plane the hand could reach over), ``Z_d`` and
``Z_r`` the position uncertainties of the person (the sensor's) and of the robot
(m).  Here "contact" is the configured minimum ``stop_distance`` (m, between
the robot's capsules and the obstacle's surface), not 0: the supervisor keeps
``L >= stop_distance + S_p``.

Default values (the simulated Baxter of ``scenarios/``, docs/transport.md,
"The separation supervisor"):

- ``reaction_time`` 0.10 s: the depth camera's frame period (33 ms at 30 Hz),
  its processing (p99 5.4 ms at 320x240, docs/perception.md), a control period
  (10 ms), the servos' ramp lag with the velocity feed-forward (~9 ms,
  wbc/world/servo.py): 57 ms, rounded up;
- ``stopping_time`` 0.15 s: the carry's EE moves at <= 0.1 m/s; the joints'
  acceleration limit (tasks/carry.yaml, 8 rad/s^2 on s0-e1 since session 12,
  4 before) stops them from the carry's 0.3-0.5 rad/s in 0.04-0.06 s (0.08-0.13
  s at 4); the value is kept, a margin over it;
- ``sensor_uncertainty`` 0.02 m: the perception's voxel (2 cm); ``robot_uncertainty``
  0.01 m: the servos' deflection under the box (~0.03 rad at e1 over ~0.3 m);
- ``stop_distance``: half of the repulsion's L_min (issue 20's floor at any
  speed), when not given.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from wbc.config.base import FieldError, Strict

NonNegative = Annotated[float, Field(ge=0.0, le=1e3)]
Positive = Annotated[float, Field(gt=0.0, le=1e3)]


Axis = Literal["x", "y", "z"]


class RelaxConfig(Strict):
    """The supervisor's first step: the EE target may drift along the grasp
    frame's ``translation`` and ``rotation`` axes (its z is the squeeze axis),
    within the bounds, to give the repulsion what it lacks
    (:mod:`wbc.transport.relax`; SI units)."""

    #: relax at all (off by default: measured to cost the partner's grip, docs/transport.md)
    enabled: bool = False
    #: grasp-frame axes the EE may turn about (z: the squeeze axis: the box turns
    #: between the palms, which the squeeze holds either way)
    rotation: list[Axis] = ["z"]
    #: grasp-frame axes the EE may move along (none by default: z is the
    #: admittance's, and x, y move the partner's side of the box)
    translation: list[Axis] = []
    #: rad, the largest turn about each rotation axis
    rotation_bound: Annotated[float, Field(gt=0.0, le=1.0)] = 0.15
    #: m, the largest move along each translation axis (issue 20: <= 20 mm)
    translation_bound: Annotated[float, Field(gt=0.0, le=0.05)] = 0.015
    #: rad/s and m/s, the drift's rate limits
    rotation_rate: Positive = 0.5
    translation_rate: Positive = 0.05
    #: m/s per (m/s or rad/s): the damping of the drift's least squares
    damping: Positive = 0.1
    #: the damping of the EE Jacobian's pseudo-inverse (m or rad)
    jacobian_damping: Positive = 0.01
    #: rad, a joint this close to a limit does not count for the drift's effect
    limit_band: NonNegative = 0.05
    #: m: the drift acts for obstacles closer than L_min + margin
    margin: NonNegative = 0.05
    #: s with no obstacle inside L_min + margin before the drift returns
    hold_time: NonNegative = 0.3
    #: s, the drift returns from its bound to 0 over this
    release_time: Positive = 1.0

    @model_validator(mode="after")
    def _distinct(self) -> RelaxConfig:
        for name in ("rotation", "translation"):
            axes = getattr(self, name)
            if len(set(axes)) != len(axes):
                raise FieldError(f"an axis is named twice: {axes}", (name,), axes)
        return self


class SeparationConfig(Strict):
    """The separation supervisor's settings (module docstring; SI units)."""

    #: run the supervisor (a stage ``separation`` after ``obstacles``, with a repulsion)
    enabled: bool = True
    #: how it slows and stops the carry: ``"distance"`` (the default), the pace from
    #: 1 at the repulsion's L_min to 0 at ``hold_fraction`` L_min; ``"iso"``,
    #: ISO/TS 15066 speed and separation monitoring (the formula above).  ``iso``
    #: pauses the carry whenever a person comes fast and near, which the carry
    #: experiments' partners do not follow (docs/transport.md, "The separation
    #: supervisor"): ``wbc experiment --separation`` runs it
    speed_monitoring: Literal["distance", "iso"] = "distance"
    #: ``distance``: the phase is held at this fraction of L_min (and closer)
    hold_fraction: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.5
    #: T_r (s): the sensor's latency + processing + a control period
    reaction_time: NonNegative = 0.10
    #: T_s (s): the robot's stopping time; the carry's pace also falls to 0 over it
    stopping_time: Positive = 0.15
    #: C (m): the intrusion distance (ISO 13855)
    intrusion: NonNegative = 0.0
    #: Z_d (m): the person's position uncertainty (the sensor's)
    sensor_uncertainty: NonNegative = 0.02
    #: Z_r (m): the robot's position uncertainty
    robot_uncertainty: NonNegative = 0.01
    #: m, the minimum separation kept (capsule surface to obstacle); None: L_min / 2
    stop_distance: NonNegative | None = None
    #: s, the pace rises back to 1 over this once the distance or the speeds allow it
    release_time: Positive = 0.5
    #: s, a state is left for a less severe one only once that one has held this
    #: long (no flicker, and no message every tick, at a boundary)
    dwell_time: NonNegative = 0.2
    #: s, the time constant of the closing-speed estimate (a first-order filter on
    #: -dL/dt; a 30 Hz camera's distances step every 3 ticks)
    speed_filter: Positive = 0.05
    #: m/s, the person's approach speed is taken as at least this (ISO/TS 15066
    #: allows a measured speed; ISO 13855's 1.6 m/s without a measurement)
    min_human_speed: NonNegative = 0.0
    #: step 1: relax the EE directions the carry needs least
    relax: RelaxConfig = Field(default_factory=RelaxConfig)
