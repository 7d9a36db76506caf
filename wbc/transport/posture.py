"""Where the posture recovery returns the arm to: the posture-reference policies (A22-A23).

The posture task ``S q' = K_r (q_ref - q)_S`` (A22-A23, weight β in the
paper's stack) brings the arm back once an obstacle has gone.  *Which*
``q_ref`` is the carry's choice, made each tick by one policy, chosen by name
in :class:`wbc.config.carry.CarryConfig` (``posture_reference``):

- ``"track"`` (:class:`TrackPosture`, the default): the measured posture
  whenever no obstacle is within ``L_max`` (β = 1), held while one is, so the
  posture task asks for nothing in free space and brings the arm back to
  where it was when the obstacle came; when the obstacle has gone the held
  reference is *released* towards the measured posture with the time constant
  ``posture_release`` (first order, per tick) and tracks it again once within
  :data:`RELEASED` of it.  A snap (``posture_release = 0``) ended the
  recovery's null-space motion (~0.2 rad/s) within one tick: a 3-4 N squeeze
  transient at the obstacle's departure (docs/transport.md).
- ``"hold"`` (:class:`HoldPosture`): the robot description's reference
  posture in free space, the posture at the obstacle's arrival while one is near.
- ``"grasp"`` (:class:`GraspPosture`): the posture at the run's first tick.
- ``"model"`` (:class:`ModelPosture`): the stack's own reference (the robot
  description's reference posture, or the stack YAML's), never changed.

A policy is told, on each tick the stack is solved, the tick's index, the
measured joints and whether the last tick was free of obstacles (β = 1), and
sets the reference through a :class:`PostureReference`: the stack's posture
task, found by its name.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

#: rad: a released reference this close to the measured posture (every joint)
#: tracks it again
RELEASED = 1e-3


class PostureReference(Protocol):
    """The reference of the posture task a policy sets (joint vectors in rad,
    ordered as the controller's joints)."""

    def set(self, q: np.ndarray) -> None:
        """Make ``q`` (all controlled joints) the reference."""
        ...

    def approach(self, q: np.ndarray, a: float) -> float:
        """Move the reference towards ``q`` by the fraction ``a`` of the way;
        returns how far it still is from ``q`` (rad, the largest joint)."""
        ...


class TaskReference:
    """The reference of a stack's posture task (``task.reference`` on the
    joints ``task.index``, rad), as a :class:`PostureReference`."""

    def __init__(self, task) -> None:
        self.task = task

    def set(self, q: np.ndarray) -> None:
        t = self.task
        t.reference = np.asarray(q, dtype=float)[t.index].copy()

    def approach(self, q: np.ndarray, a: float) -> float:
        t = self.task
        qi = q[t.index]
        t.reference = t.reference + a * (qi - t.reference)
        return float(np.max(np.abs(t.reference - qi))) if t.reference.size else 0.0


class PosturePolicy(Protocol):
    """One way of choosing the posture reference (see the module docstring)."""

    def update(self, k: int, q: np.ndarray, free: bool, ref: PostureReference) -> None:
        """Tick ``k`` of the run (the stack is solved this tick): ``q`` the measured
        joints (rad), ``free`` no obstacle within ``L_max`` on the last tick."""
        ...


class TrackPosture:
    """``"track"``: follow the measured posture in free space, hold it while an
    obstacle is near, then release it with time constant ``release`` (s; 0:
    snap) at ``dt`` (s) a tick."""

    def __init__(self, release: float, dt: float) -> None:
        if not release >= 0:
            raise ValueError(f"posture_release must be >= 0 s, got {release}")
        self.release = float(release)
        self.dt = float(dt)
        self._free = True          # the last tick seen was free
        self.releasing = False

    def update(self, k: int, q: np.ndarray, free: bool, ref: PostureReference) -> None:
        if free and not self._free and self.release > 0:
            self.releasing = True                  # the obstacle has gone: release
        if free and self.releasing:
            far = ref.approach(q, min(1.0, self.dt / self.release))
            if far < RELEASED:
                self.releasing = False
                ref.set(q)
        elif free:
            ref.set(q)                             # (A23): where recovery returns to
        self._free = free


class HoldPosture:
    """``"hold"``: the robot description's reference posture ``q_model`` (rad,
    all joints) in free space; the posture at the obstacle's arrival while one
    is near."""

    def __init__(self, q_model: np.ndarray) -> None:
        self.q_model = np.asarray(q_model, dtype=float).copy()
        self._free = True

    def update(self, k: int, q: np.ndarray, free: bool, ref: PostureReference) -> None:
        if not free and self._free:
            ref.set(q)                             # the obstacle comes: hold here
        elif free and not self._free:
            ref.set(self.q_model)
        self._free = free


class GraspPosture:
    """``"grasp"``: the posture at the run's first tick (``k == 0``)."""

    def update(self, k: int, q: np.ndarray, free: bool, ref: PostureReference) -> None:
        if k == 0:
            ref.set(q)


class ModelPosture:
    """``"model"``: the stack's own reference, never changed."""

    def update(self, k: int, q: np.ndarray, free: bool, ref: PostureReference) -> None:
        return None


#: the policies by their name in the carry config, each made from
#: ``(posture_release s, dt s, the robot description's reference posture rad)``
POLICIES: dict[str, Callable[[float, float, np.ndarray], PosturePolicy]] = {
    "track": lambda release, dt, q_model: TrackPosture(release, dt),
    "hold": lambda release, dt, q_model: HoldPosture(q_model),
    "grasp": lambda release, dt, q_model: GraspPosture(),
    "model": lambda release, dt, q_model: ModelPosture(),
}


def posture_policy(name: str, release: float, dt: float, q_model: np.ndarray) -> PosturePolicy:
    """The policy called ``name`` (:data:`POLICIES`)."""
    try:
        make = POLICIES[name]
    except KeyError:
        raise ValueError(f"posture_reference must be one of {', '.join(POLICIES)}, "
                         f"got {name!r}") from None
    return make(release, dt, q_model)
