"""Schema of a scenario's ``faults:`` list: faults injected into the world (issue 16).

Each item is one fault, chosen by its ``kind``, active from ``start`` (s, world
time) for ``duration`` (s; where a kind allows it, null: to the end of the
run).  The world injects them (:mod:`wbc.world.faults`); the controller never
reads this list: it must detect each fault from its sensors alone
(:mod:`wbc.transport.monitors`, docs/transport.md "Faults inside the loop").

=================== ============================================ =====================
kind                what the world does                          parameters
=================== ============================================ =====================
``ft_stale``        the F/T sensor re-sends its last sample      -
                    (same ``seq`` and time: it ages)
``ft_spike``        each F/T sample in the window reads ``size`` ``size`` N (squeeze,
                    N more squeeze (its force z less by size)    + harder)
``ft_nan``          each F/T sample in the window is NaN          -
``camera_dropout``  the depth camera exposes no frame             -
``partner_release`` the partner lets go of the box over ``over`` ``over`` s
                    s (squeeze and lift to 0, hands back 5 cm)
``obstacle_appear`` the obstacle ``obstacle`` (of ``obstacles:``) ``obstacle`` (name)
                    exists only in the window (parked 50 m
                    below the floor outside it): it appears at
                    its path's place at once
``servo_stuck``     joint ``joint``'s servo holds the set-point  ``joint`` (name)
                    it had at ``start`` (command ignored)
``servo_lag``       joint ``joint``'s set-point follows the       ``joint``,
                    command through a first-order lag of          ``time_constant`` s
                    ``time_constant`` s
=================== ============================================ =====================

Validation is the scenario's (:class:`wbc.config.base.Strict`: unknown keys,
NaN, inf, booleans for numbers are errors naming the file, the field, e.g.
``faults[1].size``, and the value); a fault naming an obstacle the scenario
does not have is refused by the scenario, a joint the robot does not have
when the world is built.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from wbc.config.base import Strict

NonNeg = Annotated[float, Field(ge=0.0)]
#: a fault's length (s): at most a day of simulated time
Length = Annotated[float, Field(gt=0.0, le=86400.0)]


class _Fault(Strict):
    """A fault active from ``start`` (s) for ``duration`` (s; null: to the end)."""

    start: Annotated[float, Field(ge=0.0, le=86400.0)]
    duration: Length | None = None

    def active(self, t: float) -> bool:
        """Whether the fault acts at world time ``t`` (s): ``start <= t < start +
        duration``, to 1 ns (the world's times are multiples of its step)."""
        return self.start - 1e-9 <= t and (self.duration is None
                                            or t < self.start + self.duration - 1e-9)


class FTStale(_Fault):
    """The F/T sensor re-sends its last sample (same ``seq``, same time)."""

    kind: Literal["ft_stale"]


class FTSpike(_Fault):
    """Each F/T sample taken in the window reads ``size`` N more squeeze (its
    force's z, the squeeze axis, lower by ``size``; negative: less squeeze).
    Default length: 0.02 s, one sample at 50 Hz."""

    kind: Literal["ft_spike"]
    size: Annotated[float, Field(ge=-1e3, le=1e3)] = 50.0
    duration: Length | None = 0.02


class FTNaN(_Fault):
    """Each F/T sample taken in the window is NaN (force and torque). Default
    length: 0.02 s, one sample at 50 Hz."""

    kind: Literal["ft_nan"]
    duration: Length | None = 0.02


class CameraDropout(_Fault):
    """The depth camera exposes no frame in the window (as ``camera.dropouts``)."""

    kind: Literal["camera_dropout"]


class PartnerRelease(Strict):
    """The partner lets go of the box at ``start`` (s): their squeeze and lift
    fall to zero over ``over`` s (minimum jerk) and their hands draw back 5 cm.
    For good: a person who has let go does not grasp again."""

    kind: Literal["partner_release"]
    start: Annotated[float, Field(ge=0.0, le=86400.0)]
    over: Annotated[float, Field(gt=0.0, le=10.0)] = 0.2

    def active(self, t: float) -> bool:
        return t >= self.start - 1e-9


class ObstacleAppear(_Fault):
    """The scenario's obstacle ``obstacle`` exists only from ``start`` for
    ``duration``: outside the window it is parked 50 m below the floor (out of
    every sensor's reach), inside it on its path, so it appears where its path
    puts it at once (e.g. inside ``L_min`` of the elbow)."""

    kind: Literal["obstacle_appear"]
    obstacle: Annotated[str, Field(min_length=1)]


class ServoStuck(_Fault):
    """Joint ``joint``'s servo holds the set-point it had at ``start`` and
    ignores the commands (a jammed joint, a servo that stopped listening)."""

    kind: Literal["servo_stuck"]
    joint: Annotated[str, Field(min_length=1)]


class ServoLag(_Fault):
    """Joint ``joint``'s set-point follows its command through a first-order
    lag of ``time_constant`` s (a servo far slower than it should be); its
    velocity feed-forward is ignored."""

    kind: Literal["servo_lag"]
    joint: Annotated[str, Field(min_length=1)]
    time_constant: Annotated[float, Field(gt=0.0, le=100.0)] = 1.0


Fault = Annotated[FTStale | FTSpike | FTNaN | CameraDropout | PartnerRelease | ObstacleAppear
                  | ServoStuck | ServoLag, Field(discriminator="kind")]

#: the kinds, in the table's order
KINDS = ("ft_stale", "ft_spike", "ft_nan", "camera_dropout", "partner_release",
         "obstacle_appear", "servo_stuck", "servo_lag")
