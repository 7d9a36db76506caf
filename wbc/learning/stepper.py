"""Several DMPs on one phase, advanced one control tick at a time (A3, A8-A10).

:class:`PhaseStepper` integrates the DMPs of a stage (motion and force) together,
in *phase time*, so that they can never drift apart, through pauses and speed
changes too (a time warp of the same trajectory).  It reads from each DMP only
what :class:`PhaseLockedDMP` declares; :class:`~wbc.learning.dmp.DMP` is one.

Beyond the open-loop rollout, while it runs:

* :meth:`PhaseStepper.set_goal` - a new goal, followed smoothly: the moving goal
  ``g~`` of (A8) keeps its value and decays towards the new goal,
  ``g~(t) = g + (g~(t_c) - g) exp(-alpha_2 (t - t_c) / tau)``, and the forcing
  term's goal-dependent amplitude blends to the new goal's at the same rate, so the
  acceleration does not jump.
* :meth:`PhaseStepper.add_coupling` - coupling terms ``C(t, y, dy/dt, tau)``
  [unit/s²] added to the transformation system, ``tau^2 d²y/dt² = ... + tau^2 C``
  (held over a sub-step of at most 1 ms): an obstacle avoidance
  (:class:`~wbc.learning.coupling.ObstacleAvoidance`, Hoffmann et al. 2009) or any
  user callback.
* :meth:`PhaseStepper.closed_loop` and ``advance(dt, measured=y)`` - the measured
  state closes the loop with phase stopping (Ijspeert et al. 2013, eq. 2.11-2.12):
  the phase slows by ``1 / (1 + alpha_px |y_meas - y|^2)`` while the tracking error
  grows, and ``alpha_py (y_meas - y)`` pulls the DMP towards the measured state.
  :meth:`PhaseStepper.set_state` restarts the integration from a measured state.

Without any of them the stepper runs its lean path, bit for bit the rollout's
recursion.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from wbc.config.learning import Approximator
from wbc.learning.basis import GaussianBasis
from wbc.learning.integration import discretize

#: a coupling term: ``(t [s], y, dy/dt, tau [s]) -> d²y/dt²`` over one DMP's dimensions
Coupling = Callable[[float, NDArray[np.float64], NDArray[np.float64], float],
                    NDArray[np.float64]]
#: longest integration sub-step while a coupling term acts (it is held over a sub-step)
COUPLING_SUBSTEP = 1e-3

# the stepper tabulates the forcing mixture over progress u in [0, _U_MAX]; beyond it
# the mixture is constant to ~1e-3 relative while h ~ s <= 1e-8, i.e. negligible.
_U_MAX = 4.0
_TABLE_INTERVALS = 8192


def _hermite(u_prog: float) -> tuple[int, float, float, float, float]:
    """The table interval of progress ``u`` and its cubic-Hermite weights."""
    x = (u_prog if u_prog < _U_MAX else _U_MAX) * (_TABLE_INTERVALS / _U_MAX)
    j = int(x)
    if j >= _TABLE_INTERVALS:
        j = _TABLE_INTERVALS - 1
    f = x - j
    f2 = f * f
    f3 = f2 * f
    return (j, 2.0 * f3 - 3.0 * f2 + 1.0, f3 - 2.0 * f2 + f, 3.0 * f2 - 2.0 * f3, f3 - f2)


class PhaseLockedDMP(Protocol):
    """What :class:`PhaseStepper` reads from a DMP (see :class:`~wbc.learning.dmp.DMP`).

    ``start``/``goal`` ``θ0``/``g`` (``(n_dims,)``) with their velocities, ``tau`` [s],
    gains ``K``, ``D``, ``alpha_phase`` (``alpha_1``, A3), ``alpha_goal`` (``alpha_2``,
    A8), the basis (A5) with its approximator and ``forcing_weights()``, the forcing
    term's weights scaled by ``(g - θ0)`` (A4).
    """

    n_dims: int
    K: float
    D: float
    alpha_goal: float
    moving_goal: bool
    basis: GaussianBasis
    approximator: Approximator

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

    @property
    def start_velocity(self) -> NDArray[np.float64]: ...

    @property
    def goal_velocity(self) -> NDArray[np.float64]: ...

    def configure(self, *, goal: NDArray[np.float64]) -> object: ...

    def forcing_weights(self) -> NDArray[np.float64]: ...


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
def _basis_table(n_basis: int, alpha: float, overlap: float, approximator: Approximator = "rbfn"
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Features of the basis and ``du * d/du`` of them on the stepper's progress grid."""
    basis = GaussianBasis(n_basis, alpha, overlap)
    du = _U_MAX / _TABLE_INTERVALS
    u = np.arange(_TABLE_INTERVALS + 1) * du
    s = np.exp(-alpha * u)
    psi, dpsi = basis.features_with_derivative(s, approximator)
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
        self._couplings: list[tuple[slice, Coupling]] = []
        self._closed: tuple[float, float, list[int]] | None = None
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
            psi, dpsi = _basis_table(d.n_basis, d.alpha_phase, d.basis.overlap, d.approximator)
            sw = d.forcing_weights()  # (n, n_features)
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
        self._tab_np, self._dtab_np = table, dtable
        self._tab = table.tolist()
        self._dtab = dtable.tolist()
        # the general path (goal velocity, a goal change, couplings, closed loop)
        gd = [v for d in self.dmps for v in d.goal_velocity.tolist()]
        self._gd = gd
        self._dgd = [d_ * tau * v for d_, v in zip(ds, gd, strict=True)]
        start0 = [v for d in self.dmps for v in d.start.tolist()]
        self._gc = [th - (g - v * tau) for th, g, v in zip(start0, goal, gd, strict=True)]
        self._uc = [0.0] * len(goal)
        self._goal_changed = False
        self._gtab: list[list[float]] | None = None  # (previous - current) forcing table
        self._gdtab: list[list[float]] | None = None
        self._stop = 1.0
        self._general = any(v != 0.0 for v in gd) or bool(self._couplings) \
            or self._closed is not None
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
        v0 = [v for d in self.dmps for v in d.start_velocity.tolist()]
        self._v = v0
        self._u = self._inputs(0.0)
        self.y = list(start)
        self.yd = list(v0)
        self.ydd = [(u - k * y) * self._itau2 - d1 * v
                    for u, k, y, d1, v in zip(self._u, self._k, self._theta, self._dt1, v0,
                                              strict=True)]
        self._k0 = self._k1 = self.speed = 1.0
        self.speed_rate = 0.0
        self._ramp = 0.0
        self._ramp_t = 0.0

    def _inputs(self, u_prog: float) -> list[float]:
        """``K g~ + h`` (``+ D tau g_d``) at progress ``u`` (table lookup, as in
        :meth:`advance`)."""
        s = math.exp(-self._alpha * u_prog)
        if self._general:
            gt = self.goal_signal_at(u_prog)
            m = self._mixture(u_prog, self._tab, self._dtab)
            if self._gtab is not None:
                e = self._goal_decays(u_prog)
                m = [a + ei * b for a, ei, b in
                     zip(m, e, self._mixture(u_prog, self._gtab, self._gdtab), strict=True)]
            return [k * g + s * mi + dg for k, g, mi, dg in
                    zip(self._k, gt, m, self._dgd, strict=True)]
        m = self._mixture(u_prog, self._tab, self._dtab)
        out = []
        for k, g, dl, mv, a2, mi in zip(self._k, self._goal, self._delta, self._moving,
                                        self._a2, m, strict=True):
            gt = g - dl * math.exp(-a2 * u_prog) if mv else g
            out.append(k * gt + s * mi)
        return out

    @staticmethod
    def _mixture(u_prog: float, tab: list[list[float]], dtab: list[list[float]]
                 ) -> list[float]:
        j, h00, h10, h01, h11 = _hermite(u_prog)
        return [h00 * a + h10 * b + h01 * c + h11 * d
                for a, b, c, d in zip(tab[j], dtab[j], tab[j + 1], dtab[j + 1], strict=True)]

    def _goal_decays(self, u_prog: float) -> list[float]:
        return [math.exp(-a2 * (u_prog - uc)) for a2, uc in zip(self._a2, self._uc, strict=True)]

    def goal_signal_at(self, u_prog: float) -> list[float]:
        """``g~`` of (A8) at progress ``u`` (phase time over ``tau``), per dimension: the
        goal line ``g + g_d tau (u - 1)`` plus the decaying offset it started from (at the
        start, or at the last :meth:`set_goal`)."""
        tau = self.tau
        return [g + gd * tau * (u_prog - 1.0) + (c * e if mv else 0.0)
                for g, gd, c, e, mv in zip(self._goal, self._gd, self._gc,
                                           self._goal_decays(u_prog), self._moving,
                                           strict=True)]

    @property
    def goal_signal(self) -> list[float]:
        """``g~`` of (A8) now, per dimension (the spring's moving target)."""
        return self.goal_signal_at(self.progress)

    # ---------------------------------------------------------- while it runs
    def _dims_of(self, dmp: int) -> slice:
        if not 0 <= dmp < len(self.dmps):
            raise ValueError(f"dmp must index one of the {len(self.dmps)} DMPs, got {dmp!r}")
        a = sum(d.n_dims for d in self.dmps[:dmp])
        return slice(a, a + self.dmps[dmp].n_dims)

    def set_goal(self, goal: NDArray[np.float64] | Sequence[float], dmp: int = 0) -> None:
        """A new goal for DMP ``dmp`` while running, followed without a jump: ``g~`` keeps
        its value and decays towards the new goal (A8) from now on, and the forcing
        term's goal-dependent amplitude blends to the new goal's at the same rate.  The
        DMP's ``goal`` is set too (so :meth:`reset` restarts towards it)."""
        sl = self._dims_of(dmp)
        d = self.dmps[dmp]
        u = self.progress
        gt_now = self.goal_signal_at(u)[sl]
        e_now = np.array(self._goal_decays(u)[sl]) if self._gtab is not None else 0.0
        if self._gtab is None:
            self._gtab_np = np.zeros_like(self._tab_np)
            self._gdtab_np = np.zeros_like(self._dtab_np)
        eff = self._tab_np[:, sl] + e_now * self._gtab_np[:, sl]
        deff = self._dtab_np[:, sl] + e_now * self._gdtab_np[:, sl]
        d.configure(goal=np.asarray(goal, dtype=float))
        psi, dpsi = _basis_table(d.n_basis, d.alpha_phase, d.basis.overlap, d.approximator)
        fw = d.forcing_weights()
        self._tab_np[:, sl] = psi @ fw.T
        self._dtab_np[:, sl] = dpsi @ fw.T
        self._gtab_np[:, sl] = eff - self._tab_np[:, sl]
        self._gdtab_np[:, sl] = deff - self._dtab_np[:, sl]
        self._tab, self._dtab = self._tab_np.tolist(), self._dtab_np.tolist()
        self._gtab, self._gdtab = self._gtab_np.tolist(), self._gdtab_np.tolist()
        tau = self.tau
        for i, g in zip(range(sl.start, sl.stop), d.goal.tolist(), strict=True):
            self._goal[i] = g
            self._gc[i] = gt_now[i - sl.start] - (g + self._gd[i] * tau * (u - 1.0))
            self._uc[i] = u
        self._goal_changed = True
        self._general = True

    def add_coupling(self, term: Coupling, dmp: int = 0) -> None:
        """Add a coupling term ``term(t, y, dy/dt, tau) -> d²y/dt²`` [unit/s²] to the
        transformation system of DMP ``dmp`` (``y``, ``dy/dt`` over its dimensions, in
        phase time)."""
        if not callable(term):
            raise ValueError(f"a coupling term must be callable, got {term!r}")
        self._couplings.append((self._dims_of(dmp), term))
        self._general = True

    def clear_couplings(self) -> None:
        """Remove every coupling term."""
        self._couplings.clear()
        self._general = self._goal_changed or any(v != 0.0 for v in self._gd) \
            or self._closed is not None

    def closed_loop(self, alpha_px: float, alpha_py: float = 0.0,
                    dims: Sequence[int] | None = None) -> None:
        """Close the loop on the measured state (Ijspeert et al. 2013, phase stopping):
        :meth:`advance` with ``measured`` then slows the phase by
        ``1 / (1 + alpha_px |e|^2)`` and adds ``alpha_py e`` to ``tau^2 d²y/dt²``, with
        ``e = y_measured - y`` over ``dims`` (default: all) in the DMPs' units
        (``alpha_px`` in 1/unit², ``alpha_py`` like ``K``)."""
        for name, v in (("alpha_px", alpha_px), ("alpha_py", alpha_py)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        idx = list(range(self.n_dims)) if dims is None else [int(i) for i in dims]
        if any(not 0 <= i < self.n_dims for i in idx):
            raise ValueError(f"dims must lie in [0, {self.n_dims}), got {list(idx)}")
        self._closed = (float(alpha_px), float(alpha_py), idx)
        self._general = True

    def set_state(self, y: Sequence[float] | None = None,
                  yd: Sequence[float] | None = None) -> None:
        """Restart the integration from a (measured) position and/or velocity, keeping the
        phase: the closed-loop step of movement_primitives' ``step(y, yd)``."""
        for name, v in (("y", y), ("yd", yd)):
            if v is not None:
                a = np.asarray(v, dtype=float)
                if a.shape != (self.n_dims,) or not np.all(np.isfinite(a)):
                    raise ValueError(f"{name} must be {self.n_dims} finite numbers, got {v!r}")
        if y is not None:
            self._theta = [float(v) for v in y]
        if yd is not None:
            k = self.speed * self._stop
            self._v = [float(v) / k if k > 0.0 else 0.0 for v in yd]
        self._refresh_outputs()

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
        kp, kr = self.speed * self._stop, self.speed_rate
        k2 = kp * kp
        acc = [(u - k * th) * self._itau2 - d1 * v
               for u, k, th, d1, v in zip(self._u, self._k, self._theta, self._dt1, self._v,
                                          strict=True)]
        self.y = list(self._theta)
        self.yd = [kp * v for v in self._v]
        self.ydd = [k2 * a + kr * v for a, v in zip(acc, self._v, strict=True)]

    # ------------------------------------------------------------------ stepping
    def advance(self, dt: float, measured: Sequence[float] | None = None) -> None:
        """Advance wall-clock time by ``dt`` [s]; updates ``y``, ``yd``, ``ydd`` (lists).

        ``measured``: the measured state (all dimensions; NaN where not measured) for
        :meth:`closed_loop`."""
        if not dt >= 0.0:
            raise ValueError(f"dt must be >= 0 seconds, got {dt!r}")
        if self._general:
            self._advance_general(dt, measured)
            return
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
        j, h00, h10, h01, h11 = _hermite(u_prog)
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

    def _advance_general(self, dt: float, measured: Sequence[float] | None) -> None:
        """:meth:`advance` with a goal velocity, a goal change, couplings or a closed loop."""
        self.t += dt
        dsig = self._warp(dt) if (self._ramp_t < self._ramp or self.speed != 1.0) else dt
        err = None
        stop = 1.0
        if self._closed is not None and measured is not None:
            apx, apy, idx = self._closed
            if len(measured) != self.n_dims:
                raise ValueError(f"measured must have {self.n_dims} entries, got "
                                 f"{len(measured)}")
            err = [0.0] * self.n_dims
            e2 = 0.0
            for i in idx:
                m = float(measured[i])
                if math.isfinite(m):
                    err[i] = m - self._theta[i]
                    e2 += err[i] * err[i]
            stop = 1.0 / (1.0 + apx * e2)
            err = [apy * e for e in err] if apy > 0.0 else None
        k_old = self.speed * self._stop if dt > 0.0 else 0.0
        self._stop = stop
        h = dsig * stop
        if h <= 0.0:
            self._refresh_outputs()
            return
        n_sub = max(1, math.ceil(h / COUPLING_SUBSTEP - 1e-9)) if self._couplings else 1
        hs = h / n_sub
        coeffs = self._coeffs(hs)
        tau, tau2, itau2 = self.tau, self.tau * self.tau, self._itau2
        theta, vel, uold = self._theta, self._v, self._u
        extra = [0.0] * self.n_dims
        un_all = list(uold)
        for _ in range(n_sub):
            extra = [0.0] * self.n_dims if err is None else list(err)
            for sl, term in self._couplings:
                acc = np.asarray(term(self.t, np.array(theta[sl]), np.array(vel[sl]), tau),
                                 dtype=float)
                if acc.shape != (sl.stop - sl.start,) or not np.all(np.isfinite(acc)):
                    raise ValueError(f"coupling {term!r} returned {acc!r}, expected "
                                     f"{sl.stop - sl.start} finite accelerations")
                for j, a in enumerate(acc.tolist()):
                    extra[sl.start + j] += tau2 * a
            sig = self.sigma + hs
            self.sigma = sig
            un_all = self._inputs(sig * self._inv_tau)
            for i in range(self.n_dims):
                p00, p01, p10, p11, a0, a1, b0, b1 = coeffs[i]
                th, v = theta[i], vel[i]
                uo, un = uold[i] + extra[i], un_all[i] + extra[i]
                theta[i] = p00 * th + p01 * v + a0 * uo + b0 * un
                vel[i] = p10 * th + p11 * v + a1 * uo + b1 * un
                uold[i] = un_all[i]
        kp = self.speed * stop
        kr = self.speed_rate + ((kp - k_old) / dt if self._closed is not None and dt > 0.0
                                else 0.0)
        k2 = kp * kp
        self.y = list(theta)
        self.yd = [kp * v for v in vel]
        self.ydd = [k2 * ((u + e - k * th) * itau2 - d1 * v) + kr * v
                    for u, e, k, th, d1, v in zip(un_all, extra, self._k, theta, self._dt1, vel,
                                                  strict=True)]

    def step(self, dt: float, measured: Sequence[float] | None = None) -> DMPSample:
        """:meth:`advance` by ``dt`` and return the new values as a :class:`DMPSample`."""
        self.advance(dt, measured)
        return DMPSample(t=self.t, phase=self.phase, progress=self.progress,
                         speed=self.speed * self._stop,
                         y=np.array(self.y), yd=np.array(self.yd), ydd=np.array(self.ydd))
