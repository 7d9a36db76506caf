"""Multi-dimensional DMP with the moving goal of the paper (A4-A10), and its stepper.

Transformation system, per dimension, in seconds (``tau`` = duration, see
:mod:`wbc.learning.canonical`)::

    tau * dθ1/dt = θ2                                               (A9)
    tau * dθ2/dt = K (g~ - θ1) - D θ2 + h(s; w)                      (A10)
    tau * dg~/dt = -alpha_2 (g~ - g),   g~(0) = θ0                   (A8)
    h(s; w)      = sum_i(phi_i w_i) / sum_i(phi_i) * (g - θ0) * s    (A4)

``θ1`` is the position (``y`` below) and ``θ2 = tau * dy/dt`` the scaled velocity;
everything this module returns is in physical units (``y`` [unit], ``dy/dt``
[unit/s], ``d²y/dt²`` [unit/s²]).  Defaults are the paper's: ``D = 25``,
``K = D^2/4`` (critical damping), 40 basis functions.

Choices and corrections (NOTES.md, section 1):

* **Fitting** (A6-A7) uses the same moving goal ``g~(t)`` as the rollout,
  ``f_target = tau^2 y'' - K (g~(t) - y) + D tau y'``, not the constant ``g`` of the
  paper's (A6); with the paper's (A6) the rollout of (A10) would not reproduce the
  demonstration (tested: several % of error).  ``w`` then solves (A7) by least
  squares.  The default (``method="rollout"``) does the least squares on the rollout
  itself, which is linear in ``w``, with the (A6) residual as a regulariser;
  ``"lstsq"`` is (A6-A7) as written and ``"lwr"`` Schaal's locally weighted
  regression (see :meth:`DMP.fit`).  The fit also covers a rest at the goal after the
  nominal end (``tail``), so that the DMP settles there.
* **``alpha_2``** is not given in the paper; we use ``alpha_2 = alpha_1 = ln(100)``.
  Then ``g~ - g = (θ0 - g) s``: the goal has moved 99 % of the way at the nominal
  end, and a DMP whose forcing term does not cancel the spring at the start (no
  forcing term, or a fixed-amplitude dimension given a new goal) starts with
  acceleration ``K (g - θ0) alpha_2 t / tau^3`` instead of the fixed-goal step
  ``K (g - θ0) / tau^2`` (peak over the first 5 %: 9.3 times lower).  For a fitted,
  goal-scaled dimension the moving goal changes nothing: ``(θ0 - g) s`` lies in the
  span of the forcing term (the normalised basis sums to one), so the fit absorbs it
  and the system is the "smooth scaling" DMP of Pastor et al. (2009).
* **Guard ``g == θ0``** (A4): when ``|g - θ0|`` of a dimension is below
  ``amplitude_tol`` (0.5) times the range the demonstration covers, the goal-scaled
  amplitude is ill-conditioned (a loop that returns to its start, a force that ends
  where it began: a new goal would rescale the whole profile by a ratio of small
  numbers).  That dimension then uses a *fixed* amplitude, the demonstration's
  range, frozen at fitting: its forcing term keeps its learned absolute size and a
  new goal moves only the attractor (smoothly, through A8).  ``goal_scaled`` tells
  which dimensions are which; ``amplitude_tol = 0`` scales every dimension whose
  ``g - θ0`` is not exactly 0, as the paper does.
* **``scaling="similarity"``** (beyond the paper, for a 3-D path): instead of
  scaling each axis by its own ``g - θ0`` (A4), the whole forcing vector is rotated
  and uniformly scaled so that the demonstrated start-to-goal vector maps onto the
  new one.  The path shape is then kept in space for any new goal, and the guard
  is needed only if the start-to-goal distance itself vanishes.

Integration is exact for the linear part: the input ``u = K g~ + h`` is treated as
piecewise linear over a step (first-order hold) and the 2-state spring-damper is
discretised with a matrix exponential.  :meth:`DMP.rollout` runs the whole
recursion vectorised (``scipy.signal.lfilter``); :class:`PhaseStepper` runs the
same discretisation one control tick at a time, so both agree to round-off.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc.learning._blas import single_thread_blas
from wbc.learning.basis import GaussianBasis
from wbc.learning.canonical import ALPHA_PHASE, CanonicalSystem

#: ``alpha_2`` of (A8): equal to ``alpha_1``, see the module docstring.
ALPHA_GOAL: float = ALPHA_PHASE
#: paper's damping ``D`` (Appendix C); ``K = D^2 / 4``
DEFAULT_D: float = 25.0
#: relative size of ``|g - θ0|`` below which a dimension falls back to a fixed amplitude
AMPLITUDE_TOL: float = 0.5

Scaling = Literal["axis", "similarity"]
FitMethod = Literal["rollout", "lstsq", "lwr"]
#: weight of the (A6) forcing-term residual in the "rollout" fit (regularisation)
ROLLOUT_A6_WEIGHT: float = 1e-2
#: the fit also asks the DMP to rest at the goal for this fraction of tau after the end
FIT_TAIL: float = 0.5

# the stepper tabulates the forcing mixture over progress u in [0, _U_MAX]; beyond it
# the mixture is constant to ~1e-3 relative while h ~ s <= 1e-8, i.e. negligible.
_U_MAX = 4.0
_TABLE_INTERVALS = 8192


@dataclass(frozen=True)
class DMPTrajectory:
    """A rollout sampled at ``t`` (seconds since the start).

    ``y``, ``yd``, ``ydd`` have shape ``(len(t), n_dims)`` in the DMP's units per s^k;
    ``phase`` is ``s`` of (A3) and ``goal_signal`` is ``g~`` of (A8).
    """

    t: NDArray[np.float64]
    phase: NDArray[np.float64]
    y: NDArray[np.float64]
    yd: NDArray[np.float64]
    ydd: NDArray[np.float64]
    goal_signal: NDArray[np.float64]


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


def _as_vector(value: ArrayLike, n: int, name: str) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr.copy()


def rotation_between(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Smallest rotation (n x n, det +1) taking the direction of ``a`` onto that of ``b``.

    ``R = I + G + G^2 / (1 + c)`` with ``G = b a^T - a b^T`` for unit ``a, b`` and
    ``c = a . b`` (Rodrigues' formula in n dimensions); for opposite vectors, a half
    turn in a plane containing ``a``.  Zero vectors give the identity.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n = a.shape[0]
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0.0 or nb == 0.0:
        return np.eye(n)
    if n == 1:
        return np.eye(1) * (1.0 if a[0] * b[0] > 0.0 else -1.0)
    a, b = a / na, b / nb
    c = float(a @ b)
    if c < -1.0 + 1e-12:
        p = np.zeros(n)
        p[int(np.argmin(np.abs(a)))] = 1.0
        p -= (p @ a) * a
        p /= np.linalg.norm(p)
        return np.eye(n) - 2.0 * np.outer(a, a) - 2.0 * np.outer(p, p)
    g = np.outer(b, a) - np.outer(a, b)
    return np.eye(n) + g + g @ g / (1.0 + c)


@lru_cache(maxsize=32)
def _discretize(k: float, d: float, tau: float, h: float) -> tuple[float, ...]:
    """Exact first-order-hold discretisation of ``y'' = (u - K y - D tau y') / tau^2``.

    Returns ``(p00, p01, p10, p11, a0, a1, b0, b1)`` with
    ``x_{k+1} = P x_k + a u_k + b u_{k+1}``, ``x = (y, y')``.
    """
    from scipy.linalg import expm

    f = np.zeros((4, 4))
    f[0, 1] = 1.0
    f[1, 0] = -k / tau**2
    f[1, 1] = -d / tau
    f[1, 2] = 1.0 / tau**2
    f[2, 3] = 1.0
    e = expm(f * h)
    g1, g2 = e[:2, 2], e[:2, 3] / h
    a = g1 - g2
    return (float(e[0, 0]), float(e[0, 1]), float(e[1, 0]), float(e[1, 1]),
            float(a[0]), float(a[1]), float(g2[0]), float(g2[1]))


def _simulate(coeffs: tuple[float, ...], u: NDArray[np.float64], y0: NDArray[np.float64],
              v0: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Run ``x_{k+1} = P x_k + a u_k + b u_{k+1}`` over ``u`` of shape ``(N+1, m)``.

    Vectorised: by Cayley-Hamilton each state component obeys the scalar recursion
    ``x_{k+2} = tr(P) x_{k+1} - det(P) x_k + r_k``, which ``lfilter`` runs in C.
    """
    from scipy.signal import lfilter  # imported here: scipy.signal takes ~0.5 s to import
    p00, p01, p10, p11, a0, a1, b0, b1 = coeffs
    p = np.array([[p00, p01], [p10, p11]])
    n1 = u.shape[0]
    w = (np.array([a0, a1])[:, None, None] * u[None, :-1]
         + np.array([b0, b1])[:, None, None] * u[None, 1:])  # (2, N, m)
    x = np.empty((2, n1, u.shape[1]))
    x[0, 0], x[1, 0] = y0, v0
    if n1 >= 2:
        x[:, 1] = p @ x[:, 0] + w[:, 0]
    if n1 >= 3:
        tr = p00 + p11
        det = p00 * p11 - p01 * p10
        r = w[:, 1:] + np.einsum("ij,jkl->ikl", p - tr * np.eye(2), w[:, :-1])
        zi = np.stack([tr * x[:, 1] - det * x[:, 0], -det * x[:, 1]], axis=1)
        x[:, 2:], _ = lfilter([1.0], [1.0, -tr, det], r, axis=1, zi=zi)
    return x[0], x[1]


@lru_cache(maxsize=4)
def _rollout_design(n_basis: int, alpha: float, overlap: float, k: float, d: float, tau: float,
                    h: float, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``X`` (the forcing input of each unit weight on the grid ``i h``) and ``G`` (the
    positions it produces from rest), shared by the DMPs of a stage with equal gains."""
    t = np.arange(n) * h
    s = np.exp(-alpha * t / tau)
    x = s[:, None] * GaussianBasis(n_basis, alpha, overlap).normalized(s)
    g, _ = _simulate(_discretize(k, d, tau, h), x, np.zeros(n_basis), np.zeros(n_basis))
    x.setflags(write=False)
    g.setflags(write=False)
    return x, g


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


class DMP:
    """An ``n_dims`` DMP sharing one phase, with the moving goal of (A8).

    Parameters
    ----------
    n_dims:
        Number of dimensions (e.g. 3 for an EE position).
    n_basis:
        ``N`` of (A4-A5), the number of Gaussian basis functions per dimension.
    D, K:
        Damping and stiffness of (A10); ``K`` defaults to ``D^2/4`` (critical).
    alpha_phase, alpha_goal:
        ``alpha_1`` of (A3) and ``alpha_2`` of (A8).
    moving_goal:
        ``False`` gives the plain DMP of (A1) (constant goal), kept for comparison.
    scaling:
        ``"axis"`` (A4, per dimension) or ``"similarity"`` (see the module docstring).
    amplitude_tol:
        Guard of ``g == θ0``: relative ``|g - θ0|`` below which a fixed amplitude is used.
    names:
        Optional labels of the dimensions (``("x", "y", "z")``), kept in saved models.
    """

    def __init__(self, n_dims: int, *, n_basis: int = 40, D: float = DEFAULT_D,
                 K: float | None = None, alpha_phase: float = ALPHA_PHASE,
                 alpha_goal: float = ALPHA_GOAL, moving_goal: bool = True,
                 scaling: Scaling = "axis", amplitude_tol: float = AMPLITUDE_TOL,
                 overlap: float = 0.5, names: Sequence[str] | None = None) -> None:
        if int(n_dims) != n_dims or n_dims < 1:
            raise ValueError(f"n_dims must be a positive integer, got {n_dims!r}")
        if not (D > 0.0 and math.isfinite(D)):
            raise ValueError(f"D must be positive, got {D!r}")
        if K is not None and not (K > 0.0 and math.isfinite(K)):
            raise ValueError(f"K must be positive, got {K!r}")
        if scaling not in ("axis", "similarity"):
            raise ValueError(f"scaling must be 'axis' or 'similarity', got {scaling!r}")
        if not alpha_goal > 0.0:
            raise ValueError(f"alpha_goal must be positive, got {alpha_goal!r}")
        if not 0.0 <= amplitude_tol < 1.0:
            raise ValueError(f"amplitude_tol must lie in [0, 1), got {amplitude_tol!r}")
        self.n_dims = int(n_dims)
        self.D = float(D)
        self.K = float(K) if K is not None else self.D**2 / 4.0
        self.alpha_goal = float(alpha_goal)
        self.moving_goal = bool(moving_goal)
        self.scaling: Scaling = scaling
        self.amplitude_tol = float(amplitude_tol)
        self.basis = GaussianBasis(n_basis, alpha_phase, overlap)
        if names is not None and len(names) != self.n_dims:
            raise ValueError(f"names must have {self.n_dims} entries, got {list(names)}")
        self.names: tuple[str, ...] = (tuple(names) if names is not None
                                       else tuple(f"y{i}" for i in range(self.n_dims)))
        n = self.n_dims
        #: ``w`` of (A4), shape ``(n_dims, n_basis)``; dimensionless where goal-scaled
        self.weights: NDArray[np.float64] = np.zeros((n, self.n_basis))
        #: start ``θ0``, goal ``g`` and range of the fitted demonstration
        self.fit_start: NDArray[np.float64] = np.zeros(n)
        self.fit_goal: NDArray[np.float64] = np.zeros(n)
        self.fit_span: NDArray[np.float64] = np.ones(n)
        #: per dimension: True if the forcing term scales with ``g - θ0`` (A4)
        self.goal_scaled: NDArray[np.bool_] = np.zeros(n, dtype=bool)
        #: amplitude used while fitting (``g - θ0`` or the fixed fallback)
        self.fit_amplitude: NDArray[np.float64] = np.ones(n)
        self._start = np.zeros(n)
        self._goal = np.zeros(n)
        self._tau = 1.0
        self.fitted = False

    # ------------------------------------------------------------------ parameters
    @property
    def n_basis(self) -> int:
        return self.basis.n_basis

    @property
    def alpha_phase(self) -> float:
        return self.basis.alpha_phase

    @property
    def canonical(self) -> CanonicalSystem:
        """The phase (A3) this DMP runs on."""
        return CanonicalSystem(self._tau, self.alpha_phase)

    @property
    def start(self) -> NDArray[np.float64]:
        """``θ0``: where the rollout starts (defaults to the demonstration's start)."""
        return self._start.copy()

    @start.setter
    def start(self, value: ArrayLike) -> None:
        self._start = _as_vector(value, self.n_dims, "start")

    @property
    def goal(self) -> NDArray[np.float64]:
        """``g``: where the rollout ends (defaults to the demonstration's end)."""
        return self._goal.copy()

    @goal.setter
    def goal(self, value: ArrayLike) -> None:
        self._goal = _as_vector(value, self.n_dims, "goal")

    @property
    def tau(self) -> float:
        """``tau`` in seconds: the nominal duration (time normalisation of the paper)."""
        return self._tau

    @tau.setter
    def tau(self, value: float) -> None:
        value = float(value)
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"tau must be a positive duration in seconds, got {value!r}")
        self._tau = value

    def configure(self, *, start: ArrayLike | None = None, goal: ArrayLike | None = None,
                  tau: float | None = None) -> DMP:
        """Set a new start, goal and/or duration (generalisation); returns ``self``."""
        if start is not None:
            self.start = start
        if goal is not None:
            self.goal = goal
        if tau is not None:
            self.tau = tau
        return self

    def copy(self) -> DMP:
        return copy.deepcopy(self)

    # ------------------------------------------------------------- forcing term
    def amplitude_matrix(self) -> NDArray[np.float64]:
        """``S`` with ``h(s) = s * S @ (Psi(s) w)``: the ``(g - θ0)`` factor of (A4).

        ``"axis"``: ``diag(g - θ0)``, or the fixed fitting amplitude for dimensions
        that are not goal-scaled.  ``"similarity"``: ``|g - θ0| R`` with ``R`` the
        rotation from the demonstrated start-to-goal direction to the current one.
        """
        delta = self._goal - self._start
        if self.scaling == "axis":
            return np.diag(np.where(self.goal_scaled, delta, self.fit_amplitude))
        if not self.goal_scaled[0]:
            return self.fit_amplitude[0] * np.eye(self.n_dims)
        fit_delta = self.fit_goal - self.fit_start
        return float(np.linalg.norm(delta)) * rotation_between(fit_delta, delta)

    def mixture(self, s: ArrayLike) -> NDArray[np.float64]:
        """``sum_i phi_i w_i / sum_i phi_i`` per dimension, shape ``(len(s), n_dims)``."""
        return self.basis.normalized(s) @ self.weights.T

    def forcing(self, s: ArrayLike) -> NDArray[np.float64]:
        """``h(s; w)`` of (A4) with the current start and goal, ``(len(s), n_dims)``."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        return s[:, None] * (self.mixture(s) @ self.amplitude_matrix().T)

    def goal_signal(self, t: ArrayLike) -> NDArray[np.float64]:
        """``g~(t)`` of (A8) (or the constant ``g`` without a moving goal), ``(len(t), n)``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if not self.moving_goal:
            return np.broadcast_to(self._goal, (t.size, self.n_dims)).copy()
        decay = np.exp(-self.alpha_goal * t / self._tau)
        return self._goal + (self._start - self._goal) * decay[:, None]

    # ------------------------------------------------------------------ fitting
    def fit(self, t: ArrayLike, y: ArrayLike, yd: ArrayLike | None = None,
            ydd: ArrayLike | None = None, *, method: FitMethod = "rollout",
            ridge: float = 1e-10, tail: float = FIT_TAIL,
            a6_weight: float = ROLLOUT_A6_WEIGHT) -> DMP:
        """Learn ``w`` from one trajectory (A6-A7); sets start, goal and ``tau``.

        ``t`` in seconds (strictly increasing), ``y`` of shape ``(len(t), n_dims)``;
        ``yd``/``ydd`` default to second-order finite differences of ``y`` (pass them
        when known, e.g. from a smooth GMR mean).  ``tau`` becomes the duration
        ``t[-1] - t[0]``; the target is built with the moving goal ``g~(t)`` the
        rollout uses (NOTES.md correction of (A6)).

        ``method``:

        * ``"lstsq"`` - (A6-A7) as written: least squares of ``h(s; w)`` on
          ``f_target`` (``ridge`` relative to the mean diagonal of the normal equations).
        * ``"lwr"`` - Schaal's locally weighted regression of ``f_target``, one basis
          function at a time (the paper's reference [3]).
        * ``"rollout"`` (default) - the same least squares, but on the *rollout*: the
          discretised system is linear in ``w``, so the positions it produces from rest
          at ``start`` are ``y_0(t) + G(t) w`` and ``w`` minimises their distance to the
          demonstration, plus ``a6_weight`` (0.01) times the (A6) residual, which keeps
          the forcing term close to (A6) where positions leave it free.  The
          (A6) fit assumes the DMP's state follows the demonstration exactly; when it
          cannot (a fused mean that starts with some velocity while the robot starts at
          rest, a forcing term that the basis cannot follow), the deviation integrates
          into position error.  This fit minimises that error directly: on the bench's
          fused Carry trajectory it reproduces it 1.7 times more closely than (A6), the
          analytic paths of the tests 3.5-4 times (``docs/learning.md``), with weights of
          the same size.  Needs uniformly
          sampled ``t`` (resampled otherwise); the rollout with the sampling step
          reproduces it best.

        ``tail`` (0.5): the fit also covers ``tail * tau`` after the end, where the
        target rests at the goal.  The forcing term, proportional to ``s``, does not
        vanish at the nominal end (``s = 0.01``); without the tail nothing constrains it
        there and a demonstration that ends with some velocity leaves the DMP drifting
        several percent of its range off the goal at ``1.5 tau``.
        """
        with single_thread_blas():
            return self._fit(t, y, yd, ydd, method, ridge, tail, a6_weight)

    def _fit(self, t: ArrayLike, y: ArrayLike, yd: ArrayLike | None, ydd: ArrayLike | None,
             method: FitMethod, ridge: float, tail: float, a6_weight: float) -> DMP:
        t = np.asarray(t, dtype=float).ravel()
        y = np.asarray(y, dtype=float)
        if y.ndim == 1:
            y = y[:, None]
        if y.shape != (t.size, self.n_dims):
            raise ValueError(f"y must have shape ({t.size}, {self.n_dims}), got {y.shape}")
        if t.size < 5:
            raise ValueError(f"need at least 5 samples to fit, got {t.size}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
            raise ValueError("t and y must be finite")
        if np.any(np.diff(t) <= 0.0):
            raise ValueError("t must be strictly increasing")
        if method not in ("rollout", "lstsq", "lwr"):
            raise ValueError(f"method must be 'rollout', 'lstsq' or 'lwr', got {method!r}")
        yd = np.gradient(y, t, axis=0, edge_order=2) if yd is None else np.asarray(yd, float)
        ydd = (np.gradient(yd, t, axis=0, edge_order=2) if ydd is None
               else np.asarray(ydd, float))
        if yd.ndim == 1:
            yd = yd[:, None]
        if ydd.ndim == 1:
            ydd = ydd[:, None]
        if yd.shape != y.shape or ydd.shape != y.shape:
            raise ValueError("yd and ydd must have the shape of y")
        steps = np.diff(t)
        if method == "rollout" and np.ptp(steps) > 1e-9 * steps.mean():
            tu = np.linspace(t[0], t[-1], t.size)
            y, yd, ydd = (np.column_stack([np.interp(tu, t, a[:, j]) for j in range(a.shape[1])])
                          for a in (y, yd, ydd))
            t = tu

        tt = t - t[0]
        self.tau = float(tt[-1])
        self.fit_start = y[0].copy()
        self.fit_goal = y[-1].copy()
        self._start, self._goal = self.fit_start.copy(), self.fit_goal.copy()
        span = np.ptp(y, axis=0)
        self.fit_span = np.where(span > 0.0, span, 1.0)
        delta = self.fit_goal - self.fit_start
        if self.scaling == "axis":
            self.goal_scaled = (np.abs(delta) > self.amplitude_tol * span) & (span > 0.0)
            self.fit_amplitude = np.where(self.goal_scaled, delta, self.fit_span)
        else:
            dist, size = float(np.linalg.norm(delta)), float(np.linalg.norm(span))
            scaled = dist > self.amplitude_tol * size and size > 0.0
            self.goal_scaled = np.full(self.n_dims, scaled)
            self.fit_amplitude = np.full(self.n_dims, dist if scaled else max(size, 1e-300))

        tau = self.tau
        if tail > 0.0:  # the DMP's own tail: at rest at the goal after the nominal end
            h = float(np.mean(np.diff(tt)))
            extra = tt[-1] + h * np.arange(1, int(math.ceil(tail * tau / h)) + 1)
            tt = np.concatenate([tt, extra])
            y = np.vstack([y, np.tile(self.fit_goal, (extra.size, 1))])
            yd = np.vstack([yd, np.zeros((extra.size, self.n_dims))])
            ydd = np.vstack([ydd, np.zeros((extra.size, self.n_dims))])
        f_target = tau**2 * ydd - self.K * (self.goal_signal(tt) - y) + self.D * tau * yd
        s = np.exp(-self.alpha_phase * tt / tau)
        if method == "lstsq":
            x = s[:, None] * self.basis.normalized(s)
            a = x.T @ x
            lam = ridge * float(np.trace(a)) / a.shape[0]
            w_abs = np.linalg.solve(a + lam * np.eye(a.shape[0]), x.T @ f_target)
        elif method == "rollout":
            h = float(tt[1] - tt[0])
            coeffs = _discretize(self.K, self.D, tau, h)
            x, g = _rollout_design(self.n_basis, self.alpha_phase, self.basis.overlap, self.K,
                                   self.D, tau, h, tt.size)
            nb = x.shape[1]
            y0, _ = _simulate(coeffs, self.K * self.goal_signal(tt), self._start,
                              np.zeros(self.n_dims))  # the rollout with w = 0
            c = math.sqrt(a6_weight) / self.K  # forcing residual in position units
            # normal equations of || [G; c X] w - [y - y0; c f] ||^2 (40 x 40, SPD)
            ata = g.T @ g + c * c * (x.T @ x)
            atb = g.T @ (y - y0) + c * c * (x.T @ f_target)
            lam = ridge * float(np.trace(ata)) / nb
            w_abs = np.linalg.solve(ata + lam * np.eye(nb), atb)
        else:
            phi = self.basis.activations(s)
            num = phi.T @ (s[:, None] * f_target)
            den = phi.T @ (s**2) + 1e-300
            w_abs = num / den[:, None]
        # h = s * S_fit @ m with S_fit = diag(fit_amplitude) (similarity: |delta| I)
        self.weights = w_abs.T / self.fit_amplitude[:, None]
        self.fitted = True
        return self

    # ------------------------------------------------------------------ rollout
    def inputs(self, t: ArrayLike) -> NDArray[np.float64]:
        """``u(t) = K g~(t) + h(s(t))``, the known input of the linear system (A10)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s = np.exp(-self.alpha_phase * t / self._tau)
        return self.K * self.goal_signal(t) + self.forcing(s)

    def rollout(self, dt: float = 0.01, t_end: float | None = None) -> DMPTrajectory:
        """Integrate (A8-A10) from rest at ``start`` with step ``dt`` [s] up to ``t_end``.

        ``t_end`` defaults to ``tau``; pass more to watch it settle.  Vectorised: the
        phase, the moving goal and the forcing term are closed-form functions of
        time, and the linear spring-damper is run by ``lfilter``.
        """
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be positive, got {dt!r}")
        t_end = self._tau if t_end is None else float(t_end)
        n_steps = max(int(round(t_end / dt)), 1)
        t = np.arange(n_steps + 1) * dt
        u = self.inputs(t)
        coeffs = _discretize(self.K, self.D, self._tau, float(dt))
        y, yd = _simulate(coeffs, u, self._start, np.zeros(self.n_dims))
        ydd = (u - self.K * y) / self._tau**2 - self.D / self._tau * yd
        return DMPTrajectory(t=t, phase=np.exp(-self.alpha_phase * t / self._tau), y=y, yd=yd,
                             ydd=ydd, goal_signal=self.goal_signal(t))

    def stepper(self) -> PhaseStepper:
        """A :class:`PhaseStepper` running this DMP alone, one tick at a time."""
        return PhaseStepper([self])

    # ------------------------------------------------------------- persistence
    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON parameters (see :mod:`wbc.learning.model_io`)."""
        return {
            "type": "dmp", "n_dims": self.n_dims, "names": list(self.names),
            "n_basis": self.n_basis, "overlap": self.basis.overlap, "D": self.D, "K": self.K,
            "alpha_phase": self.alpha_phase, "alpha_goal": self.alpha_goal,
            "moving_goal": self.moving_goal, "scaling": self.scaling,
            "amplitude_tol": self.amplitude_tol, "fitted": self.fitted,
            "weights": self.weights.tolist(), "fit_start": self.fit_start.tolist(),
            "fit_goal": self.fit_goal.tolist(), "fit_span": self.fit_span.tolist(),
            "goal_scaled": self.goal_scaled.tolist(),
            "fit_amplitude": self.fit_amplitude.tolist(),
            "start": self._start.tolist(), "goal": self._goal.tolist(), "tau": self._tau,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DMP:
        """Inverse of :meth:`to_dict`; raises ``KeyError``/``ValueError`` on bad data.

        The ``type`` entry picks the class (``"force"``: :class:`ForceDMP`).
        """
        if cls is DMP and data.get("type") == "force":
            from wbc.learning.force import ForceDMP

            cls = ForceDMP
        dmp = cls.__new__(cls)
        DMP.__init__(dmp, int(data["n_dims"]), n_basis=int(data["n_basis"]), D=float(data["D"]),
                     K=float(data["K"]), alpha_phase=float(data["alpha_phase"]),
                     alpha_goal=float(data["alpha_goal"]),
                     moving_goal=bool(data["moving_goal"]), scaling=data["scaling"],
                     amplitude_tol=float(data["amplitude_tol"]), overlap=float(data["overlap"]),
                     names=data["names"])
        n, nb = dmp.n_dims, dmp.n_basis
        w = np.asarray(data["weights"], dtype=float)
        if w.shape != (n, nb) or not np.all(np.isfinite(w)):
            raise ValueError(f"weights must be a finite {n}x{nb} array, got shape {w.shape}")
        dmp.weights = w
        dmp.fit_start = _as_vector(data["fit_start"], n, "fit_start")
        dmp.fit_goal = _as_vector(data["fit_goal"], n, "fit_goal")
        dmp.fit_span = _as_vector(data["fit_span"], n, "fit_span")
        dmp.fit_amplitude = _as_vector(data["fit_amplitude"], n, "fit_amplitude")
        gs = np.asarray(data["goal_scaled"], dtype=bool)
        if gs.shape != (n,):
            raise ValueError(f"goal_scaled must have {n} entries")
        dmp.goal_scaled = gs
        dmp.configure(start=data["start"], goal=data["goal"], tau=float(data["tau"]))
        dmp.fitted = bool(data["fitted"])
        return dmp

    def __repr__(self) -> str:
        return (f"DMP(n_dims={self.n_dims}, n_basis={self.n_basis}, D={self.D}, K={self.K}, "
                f"tau={self._tau:.4g} s, moving_goal={self.moving_goal}, "
                f"scaling={self.scaling!r}, fitted={self.fitted})")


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
    :meth:`DMP.rollout`, so a constant-``dt`` run reproduces the rollout.
    """

    def __init__(self, dmps: Sequence[DMP]) -> None:
        if not dmps:
            raise ValueError("need at least one DMP")
        self.dmps: tuple[DMP, ...] = tuple(dmps)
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
            got = [_discretize(k, d, self.tau, h) for k, d in self._gains]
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
