"""Faults injected into the world at run time: the scenario's ``faults:`` list (issue 16).

The schema, with what each kind does, is :mod:`wbc.config.faults`.  A
:class:`FaultInjector` is the world's (``world.faults``); the world calls it

- at every actor step (250 Hz, :meth:`FaultInjector.actor`): the servo faults
  (:meth:`wbc.world.servo.JointServo.set_fault`), the partner letting go
  (:meth:`wbc.world.partner.Partner.let_go`), an obstacle appearing
  (:meth:`wbc.world.obstacles.Obstacles.set_hidden`);
- at every F/T sample (:meth:`FaultInjector.wrench`): a stale, spiking or NaN
  sample in place of the sensor's;
- before every camera exposure (:meth:`FaultInjector.camera_dropped`).

Each fault's start and end go into the world's event log (``fault`` /
``fault_end`` with its kind and index: ground truth, for the figures and the
tests; the controller sees only its sensors, :mod:`wbc.interface`).  Units: s,
N; the F/T sample's frame is the sensor's (z the squeeze axis).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from wbc.config.faults import Fault
from wbc.interface import WrenchSample

if TYPE_CHECKING:
    from wbc.world.events import EventLog
    from wbc.world.obstacles import Obstacles
    from wbc.world.partner import Partner
    from wbc.world.servo import JointServo


class FaultInjector:
    """The scenario's faults at run time (module docstring)."""

    def __init__(self, faults: Sequence[Fault], events: EventLog, servo: JointServo,
                 partner: Partner, obstacles: Obstacles, source: object = None) -> None:
        from wbc.errors import ConfigError

        self.faults = list(faults)
        self.events = events
        self.servo, self.partner, self.obstacles = servo, partner, obstacles
        self._on = [False] * len(self.faults)
        for i, f in enumerate(self.faults):
            joint = getattr(f, "joint", None)
            if joint is not None and joint not in servo.joints:
                raise ConfigError(f"not a controlled joint (known: {servo.joints})",
                                  file=source, field=f"faults[{i}].joint", value=joint)
        for f in self.faults:                      # hidden until their window
            if f.kind == "obstacle_appear":
                obstacles.set_hidden(f.obstacle, True)

    def _of(self, kind: str, t: float):
        return [f for f in self.faults if f.kind == kind and f.active(t)]

    def actor(self, t: float) -> None:
        """Apply the faults of world time ``t`` (s) to the servo, the partner and
        the obstacles, and log each fault's start and end."""
        for i, f in enumerate(self.faults):
            on = f.active(t)
            if on == self._on[i]:
                continue
            self._on[i] = on
            self.events.add(t, "fault" if on else "fault_end", fault=f.kind, index=i)
            if f.kind == "partner_release" and on:
                self.partner.let_go(t, f.over)
            elif f.kind == "obstacle_appear":
                self.obstacles.set_hidden(f.obstacle, not on)
            elif f.kind in ("servo_stuck", "servo_lag"):
                j = self.servo.joints.index(f.joint)
                self.servo.set_fault(j, None if not on else
                                     ("stuck", 0.0) if f.kind == "servo_stuck"
                                     else ("lag", f.time_constant))

    def wrench(self, t: float, sample: WrenchSample | None,
               previous: WrenchSample | None) -> WrenchSample | None:
        """The F/T sample the controller gets at ``t`` (s): the sensor's
        ``sample``, or the ``previous`` one re-sent (``ft_stale``), NaN
        (``ft_nan``), or with ``size`` N more squeeze (``ft_spike``)."""
        if sample is None:
            return previous
        if self._of("ft_stale", t):
            return previous if previous is not None else sample
        if self._of("ft_nan", t):
            nan = np.full(3, np.nan)
            return dataclasses.replace(sample, force=nan, torque=nan.copy())
        spikes = self._of("ft_spike", t)
        if spikes:
            f = np.array(sample.force, dtype=float)
            f[2] -= sum(s.size for s in spikes)             # squeeze = -f_z
            return dataclasses.replace(sample, force=f)
        return sample

    def camera_dropped(self, t: float) -> bool:
        """Whether the camera exposes no frame at ``t`` (s)."""
        return bool(self._of("camera_dropout", t))
