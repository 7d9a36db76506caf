"""What one tick of the carry loop knows (:class:`Tick`), and the run's log (:class:`ControlLog`).

A :class:`Tick` is made by the loop with the tick's time and the previous
command, then filled in by the stages in order (:mod:`wbc.transport.stages`):
each stage reads what the stages before it wrote and writes its own fields, so
a stage inserted between two others (:class:`wbc.transport.pipeline.Pipeline`)
sees, and may change, everything the later stages will use.  SI units, world
frame unless a field says otherwise.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from wbc.interface import WrenchSample
from wbc.robot.capsules import ClosestPair


@dataclass
class Tick:
    """One tick's record; the stage that writes each field is named in brackets.

    [loop] ``k`` (0-based) of ``n`` ticks; ``t`` the tick's time (s), ``t0`` the
    run's start (s); ``q_prev`` the previous command θ_d (rad; None on the
    controller's first tick).

    [sense] ``q`` the measured joints (rad), ``dq`` their velocities (rad/s);
    ``q_base`` θ_c, the joints the command is integrated from (rad); ``ee`` the EE position from the
    controller's model at ``q`` (m); ``R`` the EE orientation held through the
    carry (the grasp's, 3x3; also the force frame's rotation); ``wrench`` the
    latest F/T sample (None before the first).

    [obstacles] ``pairs`` the closest robot-obstacle pairs; ``pace`` in [0, 1]:
    how fast the stage advances and the arm moves this tick (the source's
    ``speed_scale``; a stage may lower it).  [separation] ``separation`` the
    supervisor's state (``"clear"``, ``"slow"``, ``"stop"``; None without one),
    ``protective`` its protective separation distance S_p (m); ``relax_translation``
    (m), ``relax_rotation`` (3x3, applied on the left of ``R``) and
    ``relax_rate`` (6, m/s and rad/s) the drift of the EE target its first step
    allows (:mod:`wbc.transport.relax`; zero without it), ``relax`` the drift
    along each relaxable direction (m or rad).

    [targets] ``sample`` the stage primitive's sample (DMP target position and
    velocity, expected squeeze); ``moving`` whether the stage advanced this
    tick; ``f_d`` the expected squeeze (N, ramped in at the grasp).

    [force] ``offset`` Δx of the EE target (m) and ``offset_rate`` Δx' (m/s),
    ``offset_n`` Δx along the squeeze axis (m, > 0 towards the box); ``f_meas``
    the measured squeeze (N, filtered when force control is on); ``force_status``
    the admittance's status (``"off"`` without one).

    [stack] ``q_cmd`` θ_d (rad), ``dq_cmd`` q' (rad/s), ``ok`` (the QP solved),
    ``beta`` (A29), ``residual`` the first level's residual ``|A q' - b|`` (its
    rows weighted; the carry's EE pose task, A17-A18: m/s and rad/s together;
    NaN on a hold tick or without the solver's diagnostics).  [command]
    ``q_sent`` θ_d as sent (rad, the next tick's ``q_prev``).

    Any stage: ``hold`` a reason to hold the arm still this tick (the stack
    stage then commands θ_c with zero velocity: a stale sensor); ``stop`` a
    reason to end the run (the loop then commands the measured joints and stops);
    ``messages`` for the log.
    """

    k: int
    n: int
    t: float
    t0: float
    q_prev: np.ndarray | None = None
    # sense
    q: np.ndarray = field(default_factory=lambda: np.zeros(0))
    q_base: np.ndarray = field(default_factory=lambda: np.zeros(0))
    dq: np.ndarray = field(default_factory=lambda: np.zeros(0))
    ee: np.ndarray = field(default_factory=lambda: np.zeros(3))
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    wrench: WrenchSample | None = None
    # obstacles
    pairs: Sequence[ClosestPair] = ()
    pace: float = 1.0
    # separation
    separation: str | None = None
    protective: float = float("nan")
    relax_translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    relax_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    relax_rate: np.ndarray = field(default_factory=lambda: np.zeros(6))
    relax: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # targets
    sample: Any = None
    moving: bool = False
    f_d: float = 0.0
    # force
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    offset_rate: np.ndarray = field(default_factory=lambda: np.zeros(3))
    offset_n: float = 0.0
    f_meas: float = float("nan")
    force_status: str = "off"
    # stack, command
    q_cmd: np.ndarray | None = None
    dq_cmd: np.ndarray | None = None
    ok: bool = True
    beta: float = 1.0
    residual: float = float("nan")
    q_sent: np.ndarray | None = None
    # any stage
    hold: str | None = None
    stop: str | None = None
    messages: list[str] = field(default_factory=list)

    def say(self, message: str) -> None:
        """Add a message for the log, stamped with the tick's time."""
        self.messages.append(f"t={self.t:.2f}: {message}")


@dataclass
class ControlLog:
    """Every signal of a run, one row per tick (SI units, world frame).

    ``ee`` the EE position from the controller's model at the measured joints;
    ``x_d`` the DMP target, ``offset`` the admittance offset (so the commanded
    target is ``x_d + offset``) and ``offset_n`` its component along the
    squeeze axis (m, > 0 towards the box); ``f_d`` the expected squeeze, ``f_meas`` the
    filtered measured squeeze, ``f_raw`` the latest raw F/T sample's squeeze
    (N) and ``f_t`` the time that sample was taken (s); ``beta``, ``min_dist``
    (m, inf without obstacle), ``ok`` (the QP solved), ``force_status``;
    ``pace`` the phase's speed this tick (1 nominal), ``separation`` the
    separation supervisor's state, ``protective`` its S_p (m) and ``relax`` the
    drift of the EE target along each relaxable direction (m or rad;
    :mod:`wbc.transport.supervisor`, :mod:`wbc.transport.relax`); ``residual``
    the stack's first level's residual (the EE pose task's ``|A q' - b|``, m/s
    and rad/s; :class:`Tick`).  ``stopped``
    says why the run ended early (None if it did not); ``messages`` what the
    loop reported (a re-synchronised command, an unsolved tick).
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
    pace: list[float] = field(default_factory=list)
    separation: list[str] = field(default_factory=list)
    protective: list[float] = field(default_factory=list)
    relax: list[np.ndarray] = field(default_factory=list)
    residual: list[float] = field(default_factory=list)
    stopped: str | None = None
    messages: list[str] = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        """The log as numpy arrays."""
        keys = ("t", "q", "q_cmd", "ee", "x_d", "offset", "offset_n", "f_d", "f_meas", "f_raw",
                "f_t", "beta", "min_dist", "ok", "pace", "separation", "protective", "relax",
                "residual")
        return {k: np.asarray(getattr(self, k)) for k in keys}
