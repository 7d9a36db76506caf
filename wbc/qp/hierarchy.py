"""Strict-priority (lexicographic) least squares under hard constraints.

Level ``k`` solves the dense QP

    min_x  1/2 sum_i w_i |A_k,i x - b_k,i|^2 + 1/2 ε |x|^2
    s.t.   A_j x = A_j x*_(k-1)  for every level j < k   (their optimal values kept)
           lb <= x <= ub,  l <= C x <= u                 (hard constraints)

so a lower level acts only in the set of optima of the levels above (OpenSoT's
strict levels; placo's hard/soft priorities are the special case of one soft
level).  ``ε`` (``regularization``, 1e-9 by default) keeps every Hessian
positive definite; it is tiny, so the levels stay strict to ~1e-8.

Minimum norm.  A tiny ``ε`` alone does not pin down the directions that no
level constrains: along them the Hessian's eigenvalue is ``ε`` and a solver's
dual tolerance leaves them loose.  When the rows of all levels number fewer
than ``n`` (so some direction is certainly free), a last, well-conditioned
stage ``min 1/2 |x|^2`` s.t. every level's rows keep their optimal values (and
the hard constraints) makes the answer the minimum-norm one
(``min_norm="auto"``; ``"always"`` runs it every tick, ``"never"`` skips it).
On the paper's two-level stack with no active limit the result is exactly
(A28) at β = 0 and β = 1.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from wbc.errors import NoSolutionFound
from wbc.qp.backends import Backend, make_backend


@dataclass
class Level:
    """One priority level: rows ``A x ≈ b`` with row weights ``w >= 0``."""

    A: np.ndarray
    b: np.ndarray
    w: np.ndarray

    @property
    def active(self) -> np.ndarray:
        return self.w > 0.0


@dataclass
class Constraints:
    """Hard constraints: box ``lb <= x <= ub`` and rows ``l <= C x <= u``."""

    lb: np.ndarray
    ub: np.ndarray
    C: np.ndarray | None = None
    l: np.ndarray | None = None
    u: np.ndarray | None = None

    @property
    def n_in(self) -> int:
        return 0 if self.C is None else self.C.shape[0]


@dataclass
class SolveInfo:
    """Per-level diagnostics of the last solve."""

    iterations: list[int] = field(default_factory=list)
    residuals: list[float] = field(default_factory=list)   # weighted |A x - b| per level


class HierarchicalSolver:
    """Solve a list of :class:`Level` by strict priority.

    Args:
        n: number of variables.
        backend: ``"proxsuite"`` (dense proxsuite QPs, created once per level and
            structure, updated and warm-started every tick) or any qpsolvers
            solver name (``"osqp"``, ``"daqp"``, ``"proxqp"``, ...).
        regularization: ``ε`` of the module docstring.
        settings: backend settings (tolerances, iteration limits).
    """

    def __init__(self, n: int, backend: str = "proxsuite", regularization: float = 1e-9,
                 min_norm: str = "auto", **settings: float) -> None:
        if not regularization > 0:
            raise ValueError(f"regularization must be > 0, got {regularization}")
        if min_norm not in ("auto", "always", "never"):
            raise ValueError(f"min_norm must be 'auto', 'always' or 'never', got {min_norm!r}")
        self.min_norm = min_norm
        self._eye = np.eye(n)
        self._zero = np.zeros(n)
        self.n = n
        self.regularization = float(regularization)
        self.backend_name = backend
        self.backend: Backend = make_backend(backend, n, **settings)
        self.info = SolveInfo()
        self._reg = self.regularization * np.eye(n)

    def solve(self, levels: list[Level], cons: Constraints) -> np.ndarray:
        """Solve the stack; raise :class:`NoSolutionFound` if a level fails."""
        n = self.n
        lb, ub = cons.lb, cons.ub
        bad = np.flatnonzero(lb > ub + 1e-12)
        if bad.size:
            raise NoSolutionFound(
                f"hard bounds conflict on variable(s) {bad.tolist()}: "
                f"lb={lb[bad].tolist()} > ub={ub[bad].tolist()}", level=0, status="infeasible")
        eq_A: list[np.ndarray] = []
        x = None
        self.info = SolveInfo()
        last = len(levels) - 1
        for k, lev in enumerate(levels):
            act = lev.active
            if not act.any() and k != last:
                self.info.iterations.append(0)
                self.info.residuals.append(0.0)
                continue
            A = lev.A[act]
            b = lev.b[act]
            w = lev.w[act]
            Aw = A.T * w
            H = Aw @ A + self._reg
            g = -(Aw @ b)
            if eq_A and x is not None:
                # keep the levels above at the values of a point that satisfies the
                # box exactly (the solver's x may be outside it by its tolerance)
                E = np.vstack(eq_A)
                e = E @ np.clip(x, lb, ub)
            else:
                E = np.zeros((0, n))
                e = np.zeros(0)
            x = self.backend.solve(k, H, g, E, e, cons)
            if not np.all(np.isfinite(x)):
                raise NoSolutionFound(f"level {k}: the solver returned a non-finite solution",
                                      level=k, status="nan")
            self.info.iterations.append(self.backend.last_iterations)
            r = A @ x - b
            self.info.residuals.append(float(np.sqrt(np.sum(w * r * r))))
            if A.shape[0]:
                eq_A.append(A)
        assert x is not None
        n_rows = sum(a.shape[0] for a in eq_A)
        if self.min_norm == "always" or (self.min_norm == "auto" and n_rows < n):
            E = np.vstack(eq_A) if eq_A else np.zeros((0, n))
            x = self.backend.solve(len(levels), self._eye, self._zero, E,
                                   E @ np.clip(x, lb, ub), cons)
            if not np.all(np.isfinite(x)):
                raise NoSolutionFound("minimum-norm stage: non-finite solution",
                                      level=len(levels), status="nan")
        return x
