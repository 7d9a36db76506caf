"""Several DMPs on one phase, advanced one control tick at a time (A3, A8-A10).

:class:`PhaseStepper` integrates the DMPs of a stage (motion and force) together,
in *phase time*, so that they can never drift apart, through pauses and speed
changes too (a time warp of the same trajectory).  It reads from each DMP only
what :class:`PhaseLockedDMP` declares; :class:`~wbc.learning.dmp.DMP` is one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from wbc.learning.basis import GaussianBasis
from wbc.learning.integration import discretize

# the stepper tabulates the forcing mixture over progress u in [0, _U_MAX]; beyond it
# the mixture is constant to ~1e-3 relative while h ~ s <= 1e-8, i.e. negligible.
_U_MAX = 4.0
_TABLE_INTERVALS = 8192


class PhaseLockedDMP(Protocol):
    """What :class:`PhaseStepper` reads from a DMP (see :class:`~wbc.learning.dmp.DMP`).

    ``start``/``goal`` ``θ0``/``g`` (``(n_dims,)``), ``tau`` [s], gains ``K``, ``D``,
    ``alpha_phase`` (``alpha_1``, A3), ``alpha_goal`` (``alpha_2``, A8), the basis
    (A5) and ``amplitude_matrix() @ weights``, the forcing term's weights scaled
    by ``(g - θ0)`` (A4).
    """

    n_dims: int
    K: float
    D: float
    alpha_goal: float
    moving_goal: bool
    basis: GaussianBasis
    weights: NDArray[np.float64]

    @property
    def n_basis(self) -> int: ...

    @property
    def alpha_phase(self) -> float: ...

    @property
    def tau(self) -> float: ...

    @property
    def start(self) -> NDArray[np.float64]: ...

    @property
    def goal(self) -> NDArray[np.float64]: ...

    def amplitude_matrix(self) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class DMPSample:
    """One tick of :class:`PhaseStepper`: values at time ``t`` (wall clock since start)."""

    t: float
    phase: float
    progress: float
    speed: float
    y: NDArray[np.float64]
    yd: NDArray[np.float64]
    ydd: NDArray[np.float64]



@lru_cache(maxsize=8)
def _basis_table(n_basis: int, alpha: float, overlap: float
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Normalised basis and ``du * d/du`` of it on the stepper's progress grid."""
    basis = GaussianBasis(n_basis, alpha, overlap)
    du = _U_MAX / _TABLE_INTERVALS
    u = np.arange(_TABLE_INTERVALS + 1) * du
    s = np.exp(-alpha * u)
    psi, dpsi = basis.normalized_with_derivative(s)
    dpsi_du = dpsi * (-alpha * s)[:, None] * du
    psi.setflags(write=False)
    dpsi_du.setflags(write=False)
    return psi, dpsi_du



class PhaseStepper:
    """Several DMPs on **one** phase, advanced one control tick at a time.

    All DMPs must share ``tau`` and ``alpha_1``: a stage's motion DMPs and its force
    DMP (A11-A13) are integrated together so they can never drift apart.  The state
    advances in *phase time* ``sigma`` (seconds of nominal motion); a speed factor
    ``kappa`` maps wall-clock time to it, ``d sigma/dt = kappa``:

    * :meth:`pause` ramps ``kappa`` to 0 along a smoothstep over ``ramp`` seconds
      (the partner stops), :meth:`resume` ramps it back to 1, :meth:`set_speed` to
      any value.  A pause is a time warp of the same trajectory, so every DMP stops
      at the same phase and resumes from it: positions are unchanged, velocities are
      ``kappa * dy/dsigma`` and accelerations ``kappa^2 d²y/dsigma² +
      (d kappa/dt) dy/dsigma``; ``ramp = 0`` stops at once (velocity jump).
    * :meth:`advance` is the lean control-loop call (no allocation: it updates the
      lists ``y``, ``yd``, ``ydd``); :meth:`step` wraps it and returns a
      :class:`DMPSample`.

    The forcing term is read from a cubic-Hermite table of the weighted mixture over
    progress (8192 intervals over ``u`` in [0, 4], relative error ~1e-9), rebuilt by
    :meth:`reset`; the linear part uses the same exact discretisation as
    :meth:`~wbc.learning.dmp.DMP.rollout`, so a constant-``dt`` run reproduces the rollout.
    """

    def __init__(self, dmps: Sequence[PhaseLockedDMP]) -> None:
        if not dmps:
            raise ValueError("need at least one DMP")
        self.dmps: tuple[PhaseLockedDMP, ...] = tuple(dmps)
        self.n_dims = sum(d.n_dims for d in self.dmps)
        self.t = 0.0
        self.sigma = 0.0
        self.y: list[float] = []
        self.yd: list[float] = []
        self.ydd: list[float] = []
        self.reset()

    # ------------------------------------------------------------------ set-up
    def reset(self) -> None:
        """Rebuild from the DMPs' current start, goal and ``tau``; back to ``t = 0``."""
        tau = self.dmps[0].tau
        alpha = self.dmps[0].alpha_phase
        for d in self.dmps[1:]:
            if not math.isclose(d.tau, tau, rel_tol=1e-12):
                raise ValueError(f"DMPs on one phase must share tau: {d.tau} != {tau}")
            if not math.isclose(d.alpha_phase, alpha, rel_tol=1e-12):
                raise ValueError("DMPs on one phase must share alpha_phase")
        self.tau = tau
        self._inv_tau = 1.0 / tau
        self._alpha = alpha
        ks, ds, a2, goal, delta, moving, tables, dtables = [], [], [], [], [], [], [], []
        for d in self.dmps:
            psi, dpsi = _basis_table(d.n_basis, d.alpha_phase, d.basis.overlap)
            sw = d.amplitude_matrix() @ d.weights  # (n, n_basis)
            tables.append(psi @ sw.T)
            dtables.append(dpsi @ sw.T)
            ks += [d.K] * d.n_dims
            ds += [d.D] * d.n_dims
            a2 += [d.alpha_goal] * d.n_dims
            goal += d.goal.tolist()
            delta += (d.goal - d.start).tolist()
            moving += [d.moving_goal] * d.n_dims
        self._k, self._d, self._a2 = ks, ds, a2
        self._goal, self._delta, self._moving = goal, delta, moving
        self._kt2 = [k / tau**2 for k in ks]
        self._dt1 = [d / tau for d in ds]
        self._itau2 = 1.0 / tau**2
        table = np.hstack(tables)
        dtable = np.hstack(dtables)
        self._tab = table.tolist()
        self._dtab = dtable.tolist()
        self._inv_du = _TABLE_INTERVALS / _U_MAX
        self._a2_values = sorted(set(a2))
        self._dim_params = [
            (k, g, dl, self._a2_values.index(a) if mv else -1, d1)
            for k, g, dl, mv, a, d1 in zip(ks, goal, delta, moving, a2, self._dt1, strict=True)]
        self._gains = list(zip(ks, ds, strict=True))
        self._coeff_cache: dict[float, list[tuple[float, ...]]] = {}
        self._last_h = -1.0
        self._last_coeffs: list[tuple[float, ...]] = []
        # state (per dimension, plain floats: faster than numpy for a handful of dims)
        start = [v for d in self.dmps for v in d.start.tolist()]
        self.t = 0.0
        self.sigma = 0.0
        self._theta = list(start)
        self._v = [0.0] * self.n_dims
        self._u = self._inputs(0.0)
        self.y = list(start)
        self.yd = [0.0] * self.n_dims
        self.ydd = [(u - k * y) * self._itau2
                    for u, k, y in zip(self._u, self._k, self._theta, strict=True)]
        self._k0 = self._k1 = self.speed = 1.0
        self.speed_rate = 0.0
        self._ramp = 0.0
        self._ramp_t = 0.0

    def _inputs(self, u_prog: float) -> list[float]:
        """``K g~ + h`` at progress ``u`` (table lookup, as in :meth:`advance`)."""
        s = math.exp(-self._alpha * u_prog)
        m = self._mixture(u_prog)
        out = []
        for k, g, dl, mv, a2, mi in zip(self._k, self._goal, self._delta, self._moving,
                                        self._a2, m, strict=True):
            gt = g - dl * math.exp(-a2 * u_prog) if mv else g
            out.append(k * gt + s * mi)
        return out

    def _mixture(self, u_prog: float) -> list[float]:
        x = min(u_prog, _U_MAX) * self._inv_du
        j = min(int(x), _TABLE_INTERVALS - 1)
        f = x - j
        f2 = f * f
        f3 = f2 * f
        h00 = 2.0 * f3 - 3.0 * f2 + 1.0
        h10 = f3 - 2.0 * f2 + f
        h01 = 3.0 * f2 - 2.0 * f3
        h11 = f3 - f2
        return [h00 * a + h10 * b + h01 * c + h11 * d
                for a, b, c, d in zip(self._tab[j], self._dtab[j], self._tab[j + 1],
                                      self._dtab[j + 1], strict=True)]

    def _coeffs(self, h: float) -> list[tuple[float, ...]]:
        got = self._coeff_cache.get(h)
        if got is None:
            if len(self._coeff_cache) > 16:
                self._coeff_cache.clear()
            got = [discretize(k, d, self.tau, h) for k, d in self._gains]
            self._coeff_cache[h] = got
        return got

    # ------------------------------------------------------------------ speed
    @property
    def progress(self) -> float:
        """``u = sigma / tau``: 0 at the start, 1 at the nominal end (phase 0.01)."""
        return self.sigma * self._inv_tau

    @property
    def phase(self) -> float:
        """``s`` of (A3), shared by every DMP of the stepper."""
        return math.exp(-self._alpha * self.sigma * self._inv_tau)

    @property
    def paused(self) -> bool:
        """True once a pause has been requested (also while still slowing down)."""
        return self._k1 == 0.0

    def set_speed(self, speed: float, ramp: float = 0.2) -> None:
        """Ramp the time-scaling factor ``kappa`` to ``speed`` over ``ramp`` seconds."""
        if not (speed >= 0.0 and math.isfinite(speed)):
            raise ValueError(f"speed must be >= 0, got {speed!r}")
        if not (ramp >= 0.0 and math.isfinite(ramp)):
            raise ValueError(f"ramp must be >= 0 seconds, got {ramp!r}")
        self._k0 = self.speed
        self._k1 = float(speed)
        self._ramp = float(ramp)
        self._ramp_t = 0.0
        if ramp == 0.0:
            self.speed = self._k1
            self.speed_rate = 0.0
            self._refresh_outputs()

    def pause(self, ramp: float = 0.2) -> None:
        """Stop smoothly (all DMPs hold the same phase); see :meth:`set_speed`."""
        self.set_speed(0.0, ramp)

    def resume(self, ramp: float = 0.2) -> None:
        """Ramp back to nominal speed from the phase where the pause left off."""
        self.set_speed(1.0, ramp)

    def _warp(self, dt: float) -> float:
        """Advance the speed ramp by ``dt``; returns ``d sigma`` (exact integral)."""
        k0, k1, ramp = self._k0, self._k1, self._ramp
        e0 = self._ramp_t
        if e0 >= ramp:
            self._ramp_t = e0 + dt
            self.speed, self.speed_rate = k1, 0.0
            return k1 * dt
        e1 = e0 + dt
        self._ramp_t = e1

        def integral(e: float) -> float:
            if e >= ramp:
                return k0 * ramp + (k1 - k0) * ramp * 0.5 + k1 * (e - ramp)
            x = e / ramp
            return k0 * e + (k1 - k0) * ramp * (x**3 - 0.5 * x**4)

        if e1 >= ramp:
            self.speed, self.speed_rate = k1, 0.0
        else:
            x = e1 / ramp
            self.speed = k0 + (k1 - k0) * (3.0 * x * x - 2.0 * x**3)
            self.speed_rate = (k1 - k0) * 6.0 * x * (1.0 - x) / ramp
        return integral(e1) - integral(e0)

    def _refresh_outputs(self) -> None:
        kp, kr = self.speed, self.speed_rate
        k2 = kp * kp
        acc = [(u - k * th) * self._itau2 - d1 * v
               for u, k, th, d1, v in zip(self._u, self._k, self._theta, self._dt1, self._v,
                                          strict=True)]
        self.y = list(self._theta)
        self.yd = [kp * v for v in self._v]
        self.ydd = [k2 * a + kr * v for a, v in zip(acc, self._v, strict=True)]

    # ------------------------------------------------------------------ stepping
    def advance(self, dt: float) -> None:
        """Advance wall-clock time by ``dt`` [s]; updates ``y``, ``yd``, ``ydd`` (lists)."""
        if not dt >= 0.0:
            raise ValueError(f"dt must be >= 0 seconds, got {dt!r}")
        self.t += dt
        h = self._warp(dt) if (self._ramp_t < self._ramp or self.speed != 1.0) else dt
        if h <= 0.0:  # paused: the state holds, velocities read zero
            self._refresh_outputs()
            return
        if h == self._last_h:
            coeffs = self._last_coeffs
        else:
            coeffs = self._coeffs(h)
            self._last_h, self._last_coeffs = h, coeffs
        sig = self.sigma + h
        self.sigma = sig
        u_prog = sig * self._inv_tau
        s = math.exp(-self._alpha * u_prog)
        # forcing mixture: cubic Hermite on the table
        x = (u_prog if u_prog < _U_MAX else _U_MAX) * self._inv_du
        j = int(x)
        if j >= _TABLE_INTERVALS:
            j = _TABLE_INTERVALS - 1
        f = x - j
        f2 = f * f
        f3 = f2 * f
        h00 = 2.0 * f3 - 3.0 * f2 + 1.0
        h10 = f3 - 2.0 * f2 + f
        h01 = 3.0 * f2 - 2.0 * f3
        h11 = f3 - f2
        t0, d0, t1, d1 = self._tab[j], self._dtab[j], self._tab[j + 1], self._dtab[j + 1]
        kp, kr = self.speed, self.speed_rate
        k2 = kp * kp
        itau2 = self._itau2
        # goal decay per distinct alpha_2 (with the default alpha_2 = alpha_1 it is s)
        decays = [s if a == self._alpha else math.exp(-a * u_prog) for a in self._a2_values]
        theta, vel, uold = self._theta, self._v, self._u
        ys, yds, ydds = self.y, self.yd, self.ydd
        for i, (k, g, dl, ia, dt1) in enumerate(self._dim_params):
            gt = g - dl * decays[ia] if ia >= 0 else g
            un = k * gt + s * (h00 * t0[i] + h10 * d0[i] + h01 * t1[i] + h11 * d1[i])
            p00, p01, p10, p11, a0, a1, b0, b1 = coeffs[i]
            th = theta[i]
            v = vel[i]
            uo = uold[i]
            thn = p00 * th + p01 * v + a0 * uo + b0 * un
            vn = p10 * th + p11 * v + a1 * uo + b1 * un
            theta[i] = ys[i] = thn
            vel[i] = vn
            uold[i] = un
            yds[i] = kp * vn
            ydds[i] = k2 * ((un - k * thn) * itau2 - dt1 * vn) + kr * vn

    def step(self, dt: float) -> DMPSample:
        """:meth:`advance` by ``dt`` and return the new values as a :class:`DMPSample`."""
        self.advance(dt)
        return DMPSample(t=self.t, phase=self.phase, progress=self.progress, speed=self.speed,
                         y=np.array(self.y), yd=np.array(self.yd), ydd=np.array(self.ydd))
