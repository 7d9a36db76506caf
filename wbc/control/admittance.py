"""Admittance force control (A14-A15), as NOTES §2 reads it.

The controller turns the squeeze-force error into an offset ``Δx`` of the EE
target, integrated twice and added to the DMP target, ``x^_d = x_d + Δx``:

    Δx'' = -K_p Δx - K_v Δx' - K_f (F_r - F_d)          (per axis, diagonal gains)

in the *force frame*: the F/T sensor frame (``right_gripper`` on Baxter), whose
z axis is the squeeze axis pointing from the robot into the box.  ``F_r`` and
``F_d`` are the measured and expected forces the robot exerts on the box along
each axis (N; on the squeeze axis, the squeeze, positive when squeezing).  The
sign is the paper's behaviour (Fig. C1c): too much force and the offset goes
negative along z (the arm backs away from the box); too little and it closes
in.  (The paper writes ``K_p(X_d - X) - K_v X'`` with the names of K_p and K_v
swapped and no force gain; NOTES §2.)  Only the axes in ``active`` move: in the
carry, the squeeze axis alone.  The offset is returned in the world frame.

Sensor handling.  The F/T sensor gives a new sample every 0.02 s (50 Hz); the
control loop may run faster.  Each new sample (a new ``seq``) goes through a
first-order low-pass filter (cutoff ``filter_hz``); between samples the last
filtered force is held.  A sample older than ``stale_after`` (default 0.1 s,
five missed samples) makes the controller hold its offset still (status
``STALE``); after ``stop_after`` (default 0.5 s) with no fresh sample, status
``STOP``: the caller must bring the robot to a safe stop.  A non-finite sample
is never used (it counts as missing).

Bounds.  ``|Δx_i| <= max_offset`` (m).  At the bound the offset stops and its
velocity is zeroed, and integration resumes as soon as the force error points
back inside, so there is no wind-up; ``saturated`` says when it happens.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np


class ForceStatus(enum.Enum):
    OK = "ok"
    NO_SAMPLE = "no_sample"    # no sample yet: offset held at zero
    STALE = "stale"            # sample too old: offset held
    STOP = "stop"              # no sample for too long: stop the robot


@dataclass
class AdmittanceGains:
    """Diagonal gains of (A14-A15), per force-frame axis (x, y, z).

    ``K_p`` (1/s²) pulls the offset back to zero, ``K_v`` (1/s) damps it, ``K_f``
    (m/(N s²)) turns force error into offset acceleration.  Defaults, on the
    squeeze axis only: against a partner's arm of stiffness ``k`` = 300-1000 N/m
    (:mod:`wbc.world.partner`), ``K_f k`` = 180-600 1/s² and ``K_v = 40`` 1/s
    damp it near critically (``2 sqrt(K_f k)`` = 27-49); ``K_p = 1`` 1/s² lets the
    offset drift home slowly, costing a steady force error of ``K_p/(K_p + K_f
    k)`` < 0.6 % of the error it corrects.
    """

    K_p: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    K_v: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 40.0]))
    K_f: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.6]))
    active: np.ndarray = field(default_factory=lambda: np.array([False, False, True]))

    def __post_init__(self) -> None:
        for name in ("K_p", "K_v", "K_f"):
            v = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (3,)).copy()
            if not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"admittance gain {name} must be finite and >= 0, got {v}")
            setattr(self, name, v)
        self.active = np.broadcast_to(np.asarray(self.active, dtype=bool), (3,)).copy()


class AdmittanceController:
    """(A14-A15) with sensor hold, filter, staleness and bounds; see the module docstring."""

    def __init__(self, gains: AdmittanceGains | None = None, filter_hz: float = 10.0,
                 max_offset: float = 0.05, stale_after: float = 0.1,
                 stop_after: float = 0.5) -> None:
        if not filter_hz > 0:
            raise ValueError(f"filter_hz must be > 0, got {filter_hz}")
        if not max_offset > 0:
            raise ValueError(f"max_offset must be > 0 m, got {max_offset}")
        if not 0 < stale_after < stop_after:
            raise ValueError(f"need 0 < stale_after < stop_after, got {stale_after}, {stop_after}")
        self.gains = gains or AdmittanceGains()
        self.filter_hz = float(filter_hz)
        self.max_offset = float(max_offset)
        self.stale_after = float(stale_after)
        self.stop_after = float(stop_after)
        self.reset()

    def reset(self) -> None:
        """Zero the offset, its velocity and the filter."""
        self.offset = np.zeros(3)          # Δx in the force frame (m)
        self.velocity = np.zeros(3)        # Δx' (m/s)
        self.force = None                  # filtered F_r (N), force frame
        self._seq = None
        self._t_sample = -math.inf
        self._t_filter = None
        self.status = ForceStatus.NO_SAMPLE
        self.saturated = np.zeros(3, dtype=bool)

    def observe(self, t_sample: float, seq: int, force: np.ndarray) -> bool:
        """Feed a sensor sample (time s, sequence number, force N in the force
        frame, robot-on-box convention).  Returns True if it was new and used."""
        if seq == self._seq:
            return False
        f = np.asarray(force, dtype=float)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            return False   # never use a broken sample; it counts as missing
        self._seq = seq
        if self.force is None:
            self.force = f.copy()
        else:
            dt = max(t_sample - (self._t_filter if self._t_filter is not None else t_sample), 0.0)
            a = 1.0 - math.exp(-2.0 * math.pi * self.filter_hz * dt) if dt > 0 else 1.0
            self.force += a * (f - self.force)
        self._t_filter = t_sample
        self._t_sample = t_sample
        return True

    def step(self, t: float, dt: float, F_d: np.ndarray) -> np.ndarray:
        """Advance the offset by ``dt`` (s) at time ``t`` towards the expected force
        ``F_d`` (N, force frame).  Returns ``Δx`` in the force frame (m)."""
        if self.force is None:
            self.status = ForceStatus.NO_SAMPLE
            return self.offset.copy()
        age = t - self._t_sample
        if age > self.stop_after:
            self.status = ForceStatus.STOP
            self.velocity[:] = 0.0
            return self.offset.copy()
        if age > self.stale_after:
            self.status = ForceStatus.STALE
            self.velocity[:] = 0.0
            return self.offset.copy()
        self.status = ForceStatus.OK
        g = self.gains
        err = self.force - np.asarray(F_d, dtype=float)          # F_r - F_d
        acc = -g.K_p * self.offset - g.K_v * self.velocity - g.K_f * err
        acc[~g.active] = 0.0
        # semi-implicit Euler: velocity first, then position
        self.velocity += acc * dt
        self.velocity[~g.active] = 0.0
        new = self.offset + self.velocity * dt
        lim = self.max_offset
        over = np.abs(new) > lim
        # anti-windup: stop at the bound, and keep no velocity pushing outwards
        self.saturated = over
        if over.any():
            new = np.clip(new, -lim, lim)
            self.velocity[over] = 0.0
        self.offset = new
        return self.offset.copy()

    def world_offset(self, R_force_frame: np.ndarray) -> np.ndarray:
        """``Δx`` in the world frame, given the force frame's rotation (3x3)."""
        return R_force_frame @ self.offset
