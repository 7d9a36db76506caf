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

Integration is exact for the linear part (:mod:`wbc.learning.integration`): the
input ``u = K g~ + h`` is treated as piecewise linear over a step (first-order hold)
and the 2-state spring-damper is discretised with a matrix exponential.
:meth:`DMP.rollout` runs the whole recursion vectorised (``scipy.signal.lfilter``);
:class:`~wbc.learning.stepper.PhaseStepper` runs the same discretisation one control
tick at a time, so both agree to round-off.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc.config.learning import (
    ALPHA_GOAL,
    ALPHA_PHASE,
    AMPLITUDE_TOL,
    DEFAULT_D,
    FIT_RIDGE,
    FIT_TAIL,
    FIT_TAIL_WEIGHT,
    ROLLOUT_A6_WEIGHT,
    Approximator,
    FitMethod,
    GoalResponse,
    Scaling,
)
from wbc.learning._blas import single_thread_blas
from wbc.learning.basis import GaussianBasis
from wbc.learning.canonical import CanonicalSystem
from wbc.learning.integration import discretize, rollout_design, simulate
from wbc.learning.rotation import rotation_between
from wbc.learning.stepper import PhaseStepper

__all__ = ["ALPHA_GOAL", "AMPLITUDE_TOL", "DEFAULT_D", "DMP", "DMPTrajectory", "FIT_TAIL",
           "FitMethod", "ROLLOUT_A6_WEIGHT", "Scaling", "rotation_between"]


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



def _as_vector(value: ArrayLike, n: int, name: str) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr.copy()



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
    approximator:
        The forcing term's function approximator: ``"rbfn"`` (A4) or ``"lwr"`` (local
        lines, see :mod:`wbc.learning.basis`).
    goal_response:
        How a dimension of fixed amplitude follows a new goal: ``"min_jerk"`` (the
        learned path plus a minimum-jerk transfer to the new goal, complete at the
        nominal end) or ``"spring"`` (the moving goal (A8) alone, which lags).

    Units are the user's: ``y`` in any unit, ``t`` and ``tau`` in seconds.
    """

    #: the ``type`` of this class in saved models (:meth:`to_dict`)
    kind: ClassVar[str] = "dmp"
    _kinds: ClassVar[dict[str, type[DMP]]] = {}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "kind" in cls.__dict__:
            DMP._kinds[cls.kind] = cls

    def __init__(self, n_dims: int, *, n_basis: int = 40, D: float = DEFAULT_D,
                 K: float | None = None, alpha_phase: float = ALPHA_PHASE,
                 alpha_goal: float = ALPHA_GOAL, moving_goal: bool = True,
                 scaling: Scaling = "axis", amplitude_tol: float = AMPLITUDE_TOL,
                 overlap: float = 0.5, names: Sequence[str] | None = None,
                 approximator: Approximator = "rbfn",
                 goal_response: GoalResponse = "min_jerk") -> None:
        if int(n_dims) != n_dims or n_dims < 1:
            raise ValueError(f"n_dims must be a positive integer, got {n_dims!r}")
        if not (D > 0.0 and math.isfinite(D)):
            raise ValueError(f"D must be positive, got {D!r}")
        if K is not None and not (K > 0.0 and math.isfinite(K)):
            raise ValueError(f"K must be positive, got {K!r}")
        if scaling not in ("axis", "similarity"):
            raise ValueError(f"scaling must be 'axis' or 'similarity', got {scaling!r}")
        if not (alpha_goal > 0.0 and math.isfinite(alpha_goal)):
            raise ValueError(f"alpha_goal must be positive, got {alpha_goal!r}")
        if approximator not in ("rbfn", "lwr"):
            raise ValueError(f"approximator must be 'rbfn' or 'lwr', got {approximator!r}")
        if goal_response not in ("min_jerk", "spring"):
            raise ValueError(f"goal_response must be 'min_jerk' or 'spring', "
                             f"got {goal_response!r}")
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
        self.approximator: Approximator = approximator
        self.goal_response: GoalResponse = goal_response
        if names is not None and len(names) != self.n_dims:
            raise ValueError(f"names must have {self.n_dims} entries, got {list(names)}")
        self.names: tuple[str, ...] = (tuple(names) if names is not None
                                       else tuple(f"y{i}" for i in range(self.n_dims)))
        n = self.n_dims
        #: ``w`` of (A4), shape ``(n_dims, n_features)`` (``n_basis``, or twice that for
        #: ``"lwr"``); dimensionless where goal-scaled
        self.weights: NDArray[np.float64] = np.zeros((n, self.n_features))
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
        self._start_velocity = np.zeros(n)
        self._goal_velocity = np.zeros(n)
        self._tau = 1.0
        self.fitted = False

    # ------------------------------------------------------------------ parameters
    @property
    def n_basis(self) -> int:
        return self.basis.n_basis

    @property
    def n_features(self) -> int:
        """Parameters per dimension of the forcing term (``n_basis``, ``2 n_basis`` for lwr)."""
        return self.basis.n_features(self.approximator)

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
    def start_velocity(self) -> NDArray[np.float64]:
        """``dy/dt`` at the start [unit/s] (0: the rollout starts at rest)."""
        return self._start_velocity.copy()

    @start_velocity.setter
    def start_velocity(self, value: ArrayLike) -> None:
        self._start_velocity = _as_vector(value, self.n_dims, "start_velocity")

    @property
    def goal_velocity(self) -> NDArray[np.float64]:
        """``dg/dt`` [unit/s]: the goal passes ``g`` at ``t = tau`` moving at this velocity
        and the DMP converges onto it (0: a goal at rest)."""
        return self._goal_velocity.copy()

    @goal_velocity.setter
    def goal_velocity(self, value: ArrayLike) -> None:
        self._goal_velocity = _as_vector(value, self.n_dims, "goal_velocity")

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
                  tau: float | None = None, start_velocity: ArrayLike | None = None,
                  goal_velocity: ArrayLike | None = None) -> DMP:
        """Set a new start, goal, duration, start velocity and/or goal velocity
        (generalisation; a running :class:`PhaseStepper` takes a new goal with
        :meth:`PhaseStepper.set_goal`); returns ``self``."""
        if start is not None:
            self.start = start
        if goal is not None:
            self.goal = goal
        if tau is not None:
            self.tau = tau
        if start_velocity is not None:
            self.start_velocity = start_velocity
        if goal_velocity is not None:
            self.goal_velocity = goal_velocity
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
        return self.basis.features(s, self.approximator) @ self.weights.T

    def goal_response_offset(self) -> NDArray[np.float64]:
        """``(g - θ0) - (g_fit - θ0_fit)`` on the fixed-amplitude dimensions, 0 elsewhere:
        how far the task moved the goal relative to the start where the forcing term
        does not scale with it (the amplitude of the goal response)."""
        if self.goal_response != "min_jerk":
            return np.zeros(self.n_dims)
        moved = (self._goal - self._start) - (self.fit_goal - self.fit_start)
        # a pure shift of start and goal moves nothing (below 1e-9 of the range: round-off)
        moved[np.abs(moved) <= 1e-9 * self.fit_span] = 0.0
        return np.where(self.goal_scaled, 0.0, moved)

    def forcing_weights(self) -> NDArray[np.float64]:
        """The weights of ``h = s * features(s) @ W.T``: ``S w`` of (A4) with the current
        start and goal (``S`` of :meth:`amplitude_matrix`), plus the goal response of the
        fixed-amplitude dimensions (:func:`goal_response_weights`)."""
        fw = self.amplitude_matrix() @ self.weights
        off = self.goal_response_offset()
        if np.any(off != 0.0):
            fw = fw + np.outer(off, goal_response_weights(
                self.n_basis, self.alpha_phase, self.basis.overlap, self.approximator,
                self.K, self.D, self.alpha_goal, self.moving_goal))
        return fw

    def forcing(self, s: ArrayLike) -> NDArray[np.float64]:
        """``h(s; w)`` of (A4) with the current start and goal, ``(len(s), n_dims)``."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if not np.any(self.goal_response_offset() != 0.0):
            return s[:, None] * (self.mixture(s) @ self.amplitude_matrix().T)
        return s[:, None] * (self.basis.features(s, self.approximator)
                             @ self.forcing_weights().T)

    def goal_signal(self, t: ArrayLike) -> NDArray[np.float64]:
        """``g~(t)`` of (A8) (or the constant ``g`` without a moving goal), ``(len(t), n)``.

        With a goal velocity ``g_d`` the goal moves, ``g(t) = g + g_d (t - tau)``, and
        (A8) becomes ``tau dg~/dt = -alpha_2 (g~ - g(t)) + tau g_d``, i.e.
        ``g~(t) = g(t) + (θ0 - g(0)) exp(-alpha_2 t / tau)``.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        gd = self._goal_velocity
        if not np.any(gd != 0.0):
            if not self.moving_goal:
                return np.broadcast_to(self._goal, (t.size, self.n_dims)).copy()
            decay = np.exp(-self.alpha_goal * t / self._tau)
            return self._goal + (self._start - self._goal) * decay[:, None]
        line = self._goal + np.outer(t - self._tau, gd)
        if not self.moving_goal:
            return line
        decay = np.exp(-self.alpha_goal * t / self._tau)
        return line + np.outer(decay, self._start - (self._goal - gd * self._tau))

    # ------------------------------------------------------------------ fitting
    def fit(self, t: ArrayLike, y: ArrayLike, yd: ArrayLike | None = None,
            ydd: ArrayLike | None = None, *, method: FitMethod = "rollout",
            ridge: float = FIT_RIDGE, tail: float = FIT_TAIL,
            a6_weight: float = ROLLOUT_A6_WEIGHT, tail_weight: float = FIT_TAIL_WEIGHT) -> DMP:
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
        several percent of its range off the goal at ``1.5 tau``.  ``tail_weight``
        weighs each tail sample against one of the demonstration in the ``"rollout"``
        fit: the DMP must be at the goal when it is finished (``t = tau``) and stay
        there (``docs/learning.md``: 100 puts it within 0.1 % of the range).
        """
        for name, v in (("ridge", ridge), ("tail", tail), ("a6_weight", a6_weight),
                        ("tail_weight", tail_weight)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        with single_thread_blas():
            return self._fit(t, y, yd, ydd, method, ridge, tail, a6_weight, tail_weight)

    def _fit(self, t: ArrayLike, y: ArrayLike, yd: ArrayLike | None, ydd: ArrayLike | None,
             method: FitMethod, ridge: float, tail: float, a6_weight: float,
             tail_weight: float) -> DMP:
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
        n_demo = tt.size
        self._start_velocity = np.zeros(self.n_dims)
        self._goal_velocity = np.zeros(self.n_dims)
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
            x = s[:, None] * self.basis.features(s, self.approximator)
            a = x.T @ x
            lam = ridge * float(np.trace(a)) / a.shape[0]
            w_abs = np.linalg.solve(a + lam * np.eye(a.shape[0]), x.T @ f_target)
        elif method == "rollout":
            h = float(tt[1] - tt[0])
            coeffs = discretize(self.K, self.D, tau, h)
            x, g = rollout_design(self.n_basis, self.alpha_phase, self.basis.overlap, self.K,
                                  self.D, tau, h, tt.size, self.approximator)
            nb = x.shape[1]
            y0, _ = simulate(coeffs, self.K * self.goal_signal(tt), self._start,
                             np.zeros(self.n_dims))  # the rollout with w = 0
            c = math.sqrt(a6_weight) / self.K  # forcing residual in position units
            # normal equations of || W^1/2 ([G; c X] w - [y - y0; c f]) ||^2 (SPD)
            if tail_weight != 1.0 and tt.size > n_demo:
                gw = g.copy()
                gw[n_demo:] *= tail_weight
            else:
                gw = g
            ata = gw.T @ g + c * c * (x.T @ x)
            atb = gw.T @ (y - y0) + c * c * (x.T @ f_target)
            lam = ridge * float(np.trace(ata)) / nb
            w_abs = np.linalg.solve(ata + lam * np.eye(nb), atb)
        elif self.approximator == "rbfn":
            phi = self.basis.activations(s)
            num = phi.T @ (s[:, None] * f_target)
            den = phi.T @ (s**2) + 1e-300
            w_abs = num / den[:, None]
        else:  # lwr: a line per basis function, each by its own weighted least squares
            w_abs = _local_lines(self.basis, s, f_target, ridge)
        # h = s * S_fit @ m with S_fit = diag(fit_amplitude) (similarity: |delta| I)
        self.weights = w_abs.T / self.fit_amplitude[:, None]
        self.fitted = True
        return self

    # ------------------------------------------------------------------ rollout
    def inputs(self, t: ArrayLike) -> NDArray[np.float64]:
        """``u(t) = K g~(t) + h(s(t))`` (``+ D tau g_d`` with a goal velocity), the known
        input of the linear system (A10), in units of ``tau^2 d²y/dt²``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s = np.exp(-self.alpha_phase * t / self._tau)
        u = self.K * self.goal_signal(t) + self.forcing(s)
        if np.any(self._goal_velocity != 0.0):
            u = u + self.D * self._tau * self._goal_velocity
        return u

    def rollout(self, dt: float = 0.01, t_end: float | None = None) -> DMPTrajectory:
        """Integrate (A8-A10) from ``start`` (at ``start_velocity``, 0 by default) with step
        ``dt`` [s] up to ``t_end``.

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
        coeffs = discretize(self.K, self.D, self._tau, float(dt))
        y, yd = simulate(coeffs, u, self._start, self._start_velocity)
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
            "type": self.kind, "n_dims": self.n_dims, "names": list(self.names),
            "n_basis": self.n_basis, "overlap": self.basis.overlap, "D": self.D, "K": self.K,
            "alpha_phase": self.alpha_phase, "alpha_goal": self.alpha_goal,
            "moving_goal": self.moving_goal, "scaling": self.scaling,
            "amplitude_tol": self.amplitude_tol, "fitted": self.fitted,
            "weights": self.weights.tolist(), "fit_start": self.fit_start.tolist(),
            "fit_goal": self.fit_goal.tolist(), "fit_span": self.fit_span.tolist(),
            "goal_scaled": self.goal_scaled.tolist(),
            "fit_amplitude": self.fit_amplitude.tolist(),
            "start": self._start.tolist(), "goal": self._goal.tolist(), "tau": self._tau,
            "start_velocity": self._start_velocity.tolist(),
            "goal_velocity": self._goal_velocity.tolist(),
            "approximator": self.approximator, "goal_response": self.goal_response,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DMP:
        """Inverse of :meth:`to_dict`; raises ``KeyError``/``ValueError`` on bad data.

        The ``type`` entry picks the class among the subclasses that declare a
        ``kind`` (``"force"``: :class:`~wbc.learning.force.ForceDMP`).
        """
        if cls is DMP:
            cls = DMP._kinds.get(str(data.get("type", DMP.kind)), DMP)
        dmp = cls.__new__(cls)
        DMP.__init__(dmp, int(data["n_dims"]), n_basis=int(data["n_basis"]), D=float(data["D"]),
                     K=float(data["K"]), alpha_phase=float(data["alpha_phase"]),
                     alpha_goal=float(data["alpha_goal"]),
                     moving_goal=bool(data["moving_goal"]), scaling=data["scaling"],
                     amplitude_tol=float(data["amplitude_tol"]), overlap=float(data["overlap"]),
                     names=data["names"], approximator=data.get("approximator", "rbfn"),
                     # files before goal responses existed follow a new goal as they did
                     goal_response=data.get("goal_response", "spring"))
        n, nb = dmp.n_dims, dmp.n_features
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
        dmp.configure(start=data["start"], goal=data["goal"], tau=float(data["tau"]),
                      start_velocity=data.get("start_velocity", np.zeros(n)),
                      goal_velocity=data.get("goal_velocity", np.zeros(n)))
        dmp.fitted = bool(data["fitted"])
        return dmp

    def __repr__(self) -> str:
        return (f"DMP(n_dims={self.n_dims}, n_basis={self.n_basis}, D={self.D}, K={self.K}, "
                f"tau={self._tau:.4g} s, moving_goal={self.moving_goal}, "
                f"scaling={self.scaling!r}, fitted={self.fitted})")


DMP._kinds[DMP.kind] = DMP


def _local_lines(basis: GaussianBasis, s: NDArray[np.float64], f: NDArray[np.float64],
                 ridge: float) -> NDArray[np.float64]:
    """Locally weighted regression of ``f ~ s (w_i + v_i (s - c_i))`` for each basis
    function ``i`` (weights ``phi_i(s)``), as dmpbbo's LWR; returns ``(2 N, n_dims)``."""
    phi = basis.activations(s)  # (n, N)
    out = np.empty((2 * basis.n_basis, f.shape[1]))
    for i in range(basis.n_basis):
        a = np.column_stack([s, s * (s - basis.centers[i])])  # (n, 2)
        aw = a * phi[:, i:i + 1]
        m = aw.T @ a
        m += (ridge * float(np.trace(m)) / 2.0 + 1e-300) * np.eye(2)
        wv = np.linalg.solve(m, aw.T @ f)
        out[i], out[basis.n_basis + i] = wv[0], wv[1]
    return out


def _min_jerk(u: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    x = np.clip(u, 0.0, 1.0)
    return (10 * x**3 - 15 * x**4 + 6 * x**5, 30 * x**2 * (1 - x) ** 2,
            60 * x - 180 * x**2 + 120 * x**3)


@lru_cache(maxsize=16)
def goal_response_weights(n_basis: int, alpha: float, overlap: float, approximator: Approximator,
                          k: float, d: float, alpha_goal: float, moving_goal: bool
                          ) -> NDArray[np.float64]:
    """Forcing weights ``w_g`` of the goal response of a fixed-amplitude dimension.

    A unit move of the goal relative to the start changes (A8)'s moving goal by
    ``1 - exp(-alpha_2 u)`` (``u = t / tau``); through the spring alone the path then
    lags (at ``u = 1`` still 2.5 % short with the paper's gains).  Adding
    ``s * features(s) @ w_g`` times the move makes the path change by a minimum-jerk
    ``b(u) = 10 u^3 - 15 u^4 + 6 u^5`` instead, complete at the nominal end; ``w_g``
    is the rollout least squares of that response on the same basis (exact discretised
    rollout over ``u`` in [0, 1.5], the rest after ``u = 1`` weighted 100 times).  It
    depends on the gains and the basis only, not on the demonstration.
    """
    n = 1500
    h = 1.0 / 1000.0
    u = np.arange(n + 1) * h
    x, g = rollout_design(n_basis, alpha, overlap, k, d, 1.0, h, n + 1, approximator)
    step = 1.0 - np.exp(-alpha_goal * u) if moving_goal else np.ones_like(u)
    y0, _ = simulate(discretize(k, d, 1.0, h), (k * step)[:, None], np.zeros(1), np.zeros(1))
    target = _min_jerk(u)[0] - y0[:, 0]
    wts = np.where(u > 1.0, 100.0, 1.0)
    ata = (g * wts[:, None]).T @ g
    lam = 1e-10 * float(np.trace(ata)) / ata.shape[0]
    w = np.linalg.solve(ata + lam * np.eye(ata.shape[0]), (g * wts[:, None]).T @ target)
    w.setflags(write=False)
    return w
