"""Evaluation events recorded by the world (ground truth, never seen by the controller).

Kinds (NOTES.md section 5: "box never dropped or crushed", "no collision"):

``grasp``        pad and hands both press on the box (> 1 N each, for 50 ms)
``lift``         the grasped box has left its support
``slip``         the box moved on the pad by more than ``box.slip_distance``
``drop``         the box is lost: it moved on the pad by more than
                 ``box.drop_distance``, lost the pad for 0.1 s, or hit the floor
``release``      the pad left the box while it rests on a support
``crush``        a normal force on the box above ``box.crush_force``
                 (``crush_end`` when it falls below 90 % of it)
``collision``    a robot link (or the pad) touches an obstacle (``collision_end``)
``obstacle_box`` an obstacle touches the carried box (``obstacle_box_end``;
                 ``force``: its net force on the box, N, at the first contact):
                 a disturbance of the world the arm could not avoid, reported
                 so that a scenario whose obstacle strikes the box is seen
``command_timeout``  no joint command for ``robot.servo.command_timeout``
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Event:
    """Something that happened at ``time`` (s); ``detail`` holds figures (SI)."""

    time: float
    kind: str
    detail: dict[str, Any] = field(default_factory=dict)

    def __str__(self) -> str:
        extra = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                          for k, v in self.detail.items())
        return f"{self.time:8.3f} s  {self.kind}" + (f"  ({extra})" if extra else "")


class EventLog(list[Event]):
    """The world's events, in time order."""

    def add(self, time: float, kind: str, **detail: Any) -> Event:
        ev = Event(float(time), kind, dict(detail))
        self.append(ev)
        return ev

    def of(self, kind: str) -> list[Event]:
        """Events of one kind."""
        return [e for e in self if e.kind == kind]

    def first(self, kind: str) -> Event | None:
        """The first event of a kind, or None."""
        return next((e for e in self if e.kind == kind), None)
