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

Feed-forward of the expected force rate.  When ``F_d`` changes (the squeeze
ramped in at the grasp, a force profile that firms up during the carry), the
offset also moves at ``F_d' / k_ff`` (``rate_stiffness`` ``k_ff``, N/m) on the
active axes, so the feedback only has to make up for the mismatch between
``k_ff`` and the true stiffness the arm pushes against.  ``k_ff`` is chosen at
the stiff end of what the arm meets (the partner's arms in series with the
arm's own compliance, 100-800 N/m, see :class:`AdmittanceGains`), so the
feed-forward never over-drives: it does at most the whole move.

Bounds.  ``|Δx_i| <= max_offset`` (m; 12 cm: against a soft partner who
squeezes much less than expected, e.g. the heavier box of ``generalize``, the
arm must push their hands back ~9 cm) and ``|Δx_i'| <= max_rate`` (m/s).
While the measured force is below ``contact_fraction`` of the expected one on
an active axis (the pad is closing on the box, or has lost it) the rate bound
is ``approach_rate`` instead: the pad meets the box gently instead of hitting
it with the speed the force error would give.  At a bound the offset (or its
rate) stops and the velocity state is clipped with it, and integration resumes
as soon as the force error points back inside, so there is no wind-up;
``saturated`` says when the offset bound is reached.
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
    (m/(N s²)) turns force error into offset acceleration.  In mechanical terms
    the offset is a virtual mass ``1/K_f`` (kg) with damping ``K_v/K_f`` (N s/m)
    and stiffness ``K_p/K_f`` (N/m) driven by the force error.

    Defaults (squeeze axis only), from the carry in the simulated world
    (``docs/transport.md`` has the measurements):

    * what the arm pushes against ranges over more than a decade: the box
      still stuck on its support by friction (the arm's own compliance, about
      1.8 kN/m along the pad normal at the grasp posture, with the pose task's
      integral action in series) down to a soft partner's arms once the box is
      carried (``K (1 - follow_gain)`` = 120-800 N/m, in series with the arm),
      plus the 2.5-4 kg of the partner's hands and the box;
    * ``K_f = 0.6`` (a virtual mass of 1.7 kg) is the largest that keeps the
      stuck-box case free of the limit cycle the F/T sampling, the filter and
      the servo delays (about 45 ms in all) otherwise give; larger values ring
      at 10-12 Hz at the grasp;
    * ``K_v = 20`` 1/s (virtual damping 33 N s/m) sets the low-frequency
      admittance ``K_f / K_v`` = 0.03 m/(N s): a 1 N error moves the pad by
      3 cm/s, fast enough to follow the box when it slides off its support;
      ``K_v = 40`` halved that and left ~1-2 N errors after lift-off, ``K_v``
      below 15 rings on stiff partners;
    * ``K_p = 1`` 1/s² lets the offset drift home slowly, at a steady force
      error of ``K_p / (K_p + K_f k)`` < 2 % of the error it corrects.

    ``K_i`` (m/(N s³), beyond the paper; default 0, the paper's law) adds
    integral action on the force error: ``- K_i ∫(F_r - F_d) dt`` in the offset
    acceleration, the integral bounded by ``integral_limit`` (N s) and frozen
    while the offset or its rate is at its bound (no wind-up).  With (A14)
    alone, following a partner who gives way at ``v`` (m/s) costs a standing
    error of ``K_v v / K_f`` (0.7-1.3 N at the 20-40 mm/s of the lift-off); the
    integral removes it.  The carry turns it on from the lift cue
    (``CARRY_FORCE_INTEGRAL`` in wbc/transport/experiments.py, docs/transport.md).
    """

    K_p: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    K_v: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 20.0]))
    K_f: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.6]))
    K_i: np.ndarray = field(default_factory=lambda: np.zeros(3))
    active: np.ndarray = field(default_factory=lambda: np.array([False, False, True]))
    #: bound on the force-error integral (N s), per axis
    integral_limit: float = 5.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.integral_limit) and self.integral_limit > 0):
            raise ValueError(f"integral_limit must be finite and > 0 N s, got "
                             f"{self.integral_limit}")
        for name in ("K_p", "K_v", "K_f", "K_i"):
            v = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (3,)).copy()
            if not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"admittance gain {name} must be finite and >= 0, got {v}")
            setattr(self, name, v)
        self.active = np.broadcast_to(np.asarray(self.active, dtype=bool), (3,)).copy()


class AdmittanceController:
    """(A14-A15) with sensor hold, filter, staleness and bounds; see the module docstring."""

    def __init__(self, gains: AdmittanceGains | None = None, filter_hz: float = 20.0,
                 max_offset: float = 0.12, stale_after: float = 0.1,
                 stop_after: float = 0.5, max_rate: float = 0.1,
                 approach_rate: float = 0.02, contact_fraction: float = 0.5,
                 rate_stiffness: float | None = 800.0) -> None:
        if not filter_hz > 0:
            raise ValueError(f"filter_hz must be > 0, got {filter_hz}")
        if not max_offset > 0:
            raise ValueError(f"max_offset must be > 0 m, got {max_offset}")
        if not 0 < approach_rate <= max_rate:
            raise ValueError(f"need 0 < approach_rate <= max_rate (m/s), got {approach_rate}, "
                             f"{max_rate}")
        if not 0 <= contact_fraction < 1:
            raise ValueError(f"contact_fraction must be in [0, 1), got {contact_fraction}")
        if rate_stiffness is not None and not rate_stiffness > 0:
            raise ValueError(f"rate_stiffness must be > 0 N/m or None, got {rate_stiffness}")
        if not 0 < stale_after < stop_after:
            raise ValueError(f"need 0 < stale_after < stop_after, got {stale_after}, {stop_after}")
        self.gains = gains or AdmittanceGains()
        self.filter_hz = float(filter_hz)
        self.max_offset = float(max_offset)
        self.stale_after = float(stale_after)
        self.stop_after = float(stop_after)
        self.max_rate = float(max_rate)
        self.approach_rate = float(approach_rate)
        self.contact_fraction = float(contact_fraction)
        self.rate_stiffness = None if rate_stiffness is None else float(rate_stiffness)
        self.reset()

    def reset(self) -> None:
        """Zero the offset, its velocity and the filter."""
        self.offset = np.zeros(3)          # Δx in the force frame (m)
        self.velocity = np.zeros(3)        # the velocity state of (A14) (m/s)
        self.integral = np.zeros(3)        # ∫(F_r - F_d) dt (N s), with K_i
        self.rate = np.zeros(3)            # Δx' actually applied: state + feed-forward, bounded
        self._F_d_prev: np.ndarray | None = None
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

    def step(self, t: float, dt: float, F_d: np.ndarray, gain_scale: float = 1.0,
             integrate: bool = True) -> np.ndarray:
        """Advance the offset by ``dt`` (s) at time ``t`` towards the expected force
        ``F_d`` (N, force frame).  Returns ``Δx`` in the force frame (m); its rate
        is :attr:`rate` (m/s), to be fed forward to the motion task.
        ``gain_scale`` multiplies ``K_f`` for this step (a heavier virtual mass
        against a stiffer environment, e.g. while the box rests on its support);
        ``integrate``: accumulate the force-error integral of ``K_i`` this step
        (the integral so far acts either way)."""
        F_d = np.asarray(F_d, dtype=float)
        F_d_prev, self._F_d_prev = self._F_d_prev, F_d.copy()
        if self.force is None:
            self.status = ForceStatus.NO_SAMPLE
            return self._hold()
        age = t - self._t_sample
        if age > self.stop_after:
            self.status = ForceStatus.STOP
            return self._hold()
        if age > self.stale_after:
            self.status = ForceStatus.STALE
            return self._hold()
        self.status = ForceStatus.OK
        g = self.gains
        on = g.active
        err = self.force - F_d                                    # F_r - F_d
        before = self.integral.copy()
        if integrate:
            self.integral[on] = np.clip(self.integral[on] + err[on] * dt,
                                        -g.integral_limit, g.integral_limit)
        acc = (-g.K_p * self.offset - g.K_v * self.velocity - gain_scale * g.K_f * err
               - g.K_i * self.integral)
        acc[~on] = 0.0
        # semi-implicit Euler: velocity first, then position
        self.velocity += acc * dt
        self.velocity[~on] = 0.0
        rate = self.velocity.copy()
        if self.rate_stiffness is not None and F_d_prev is not None and dt > 0:
            rate[on] += (F_d[on] - F_d_prev[on]) / dt / self.rate_stiffness
        touching = np.all(np.abs(self.force[on]) >= self.contact_fraction * np.abs(F_d[on]))
        vlim = self.max_rate if touching else self.approach_rate
        fast = np.abs(rate) > vlim
        if fast.any():                                            # rate bound, no wind-up
            rate = np.clip(rate, -vlim, vlim)
            self.velocity = np.clip(self.velocity, -vlim, vlim)
            self.integral[fast] = before[fast]
        new = self.offset + rate * dt
        lim = self.max_offset
        over = np.abs(new) > lim
        # anti-windup: stop at the bound, and keep no velocity pushing outwards
        self.saturated = over
        if over.any():
            new = np.clip(new, -lim, lim)
            self.velocity[over] = 0.0
            rate[over] = 0.0
            self.integral[over] = before[over]
        self.offset = new
        self.rate = rate
        return self.offset.copy()

    def _hold(self) -> np.ndarray:
        self.velocity[:] = 0.0
        self.rate = np.zeros(3)
        return self.offset.copy()

    def world_offset(self, R_force_frame: np.ndarray) -> np.ndarray:
        """``Δx`` in the world frame, given the force frame's rotation (3x3)."""
        return R_force_frame @ self.offset
