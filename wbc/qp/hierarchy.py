"""Strict-priority (lexicographic) least squares under hard constraints.

Level ``k`` solves the dense QP

    min_x  1/2 sum_i w_i |A_k,i x - b_k,i|^2 + 1/2 ε |x|^2
    s.t.   A_j x = A_j x*_(k-1)  for every level j < k   (their optimal values kept)
           lb <= x <= ub,  l <= C x <= u                 (hard constraints)

so a lower level acts only in the set of optima of the levels above (OpenSoT's
strict levels; placo's hard/soft priorities are the special case of one soft
level).

The equalities are not handed to the solver as rows: a lower level is solved
in the null space of the levels above, ``x = x* + Z z`` with ``Z`` an
orthonormal basis of that null space (from an SVD).  The kept values then hold
exactly, ``z = 0`` is always feasible (``x*`` is first put exactly inside the
box), and the solver never sees the rank-deficient, degenerate equality +
active-limit systems that make it report false infeasibility when limits are
active.  The hard constraints become rows ``lb - x* <= Z z <= ub - x*`` (and
likewise for ``C``); the first level keeps the solver's native box.  A level
left with a single free direction is an interval problem and is solved exactly
(:func:`_interval_qp`); the backend solves every other level.  If the backend
fails on a lower level even from a cold start, that level is skipped this tick
(``z = 0``: the levels above are kept) and :attr:`SolveInfo.skipped` says so.

``ε`` (``regularization``, 1e-10 by default) keeps every Hessian positive
definite; it is tiny, so the levels stay strict (its bias is ``ε/σ²`` for a
task singular value ``σ``).

Minimum norm: directions that no level fixes are settled by a last,
well-conditioned stage ``min 1/2 |x* + Z z|^2`` under the hard constraints
(``min_norm="auto"`` runs it when such directions are left; ``"always"``,
``"never"``).  On the paper's two-level stack with no active limit the result
is exactly (A28) at β = 0 and β = 1.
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

    lb: np.ndarray | None
    ub: np.ndarray | None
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
    #: (level, reason) of levels the backend could not solve, left at z = 0 (the
    #: levels above kept exactly, that level not served this tick)
    skipped: list[tuple[int, str]] = field(default_factory=list)


class HierarchicalSolver:
    """Solve a list of :class:`Level` by strict priority.

    Args:
        n: number of variables.
        backend: ``"proxsuite"`` (dense proxsuite QPs, created once per level and
            structure, updated and warm-started every tick) or any qpsolvers
            solver name (``"osqp"``, ``"daqp"``, ``"proxqp"``, ...).
        regularization: ``ε`` of the module docstring.
        min_norm: ``"auto"``, ``"always"`` or ``"never"`` (module docstring).
        rank_tol: relative singular-value threshold deciding which directions a
            level fixes.
        settings: backend settings (tolerances, iteration limits).
    """

    def __init__(self, n: int, backend: str = "proxsuite", regularization: float = 1e-10,
                 min_norm: str = "auto", rank_tol: float = 1e-9, **settings: float) -> None:
        if not regularization > 0:
            raise ValueError(f"regularization must be > 0, got {regularization}")
        if min_norm not in ("auto", "always", "never"):
            raise ValueError(f"min_norm must be 'auto', 'always' or 'never', got {min_norm!r}")
        self.n = n
        self.regularization = float(regularization)
        self.min_norm = min_norm
        self.rank_tol = float(rank_tol)
        self.backend_name = backend
        self.backend: Backend = make_backend(backend, n, **settings)
        self.info = SolveInfo()
        self._eye = np.eye(n)

    def _subproblem(self, k: int, H: np.ndarray, g: np.ndarray, x: np.ndarray, Z: np.ndarray,
                    cons: Constraints) -> np.ndarray:
        """Solve ``min 1/2 z^T H z + g^T z`` s.t. the hard constraints on ``x + Z z``."""
        m = Z.shape[1]
        rows = [Z]
        lo = [cons.lb - x]
        up = [cons.ub - x]
        if cons.n_in:
            rows.append(cons.C @ Z)
            Cx = cons.C @ x
            lo.append(cons.l - Cx)
            up.append(cons.u - Cx)
        R, lo_, up_ = np.vstack(rows), np.concatenate(lo), np.concatenate(up)
        if m == 1:
            return np.array([_interval_qp(H[0, 0], g[0], R[:, 0], lo_, up_)])
        sub = Constraints(None, None, R, lo_, up_)
        E, e = np.zeros((0, m)), np.zeros(0)
        try:
            return self.backend.solve(k, H, g, E, e, sub)
        except NoSolutionFound:
            pass
        try:  # the backend dropped its warm start: once more from a cold start
            return self.backend.solve(k, H, g, E, e, sub)
        except NoSolutionFound as exc:
            # z = 0 is feasible by construction: keep the levels above, skip this one
            self.info.skipped.append((k, str(exc)))
            return np.zeros(m)

    def solve(self, levels: list[Level], cons: Constraints) -> np.ndarray:
        """Solve the stack; raise :class:`NoSolutionFound` if a level fails."""
        n = self.n
        lb, ub = cons.lb, cons.ub
        bad = np.flatnonzero(lb > ub + 1e-12)
        if bad.size:
            raise NoSolutionFound(
                f"hard bounds conflict on variable(s) {bad.tolist()}: "
                f"lb={lb[bad].tolist()} > ub={ub[bad].tolist()}", level=0, status="infeasible")
        self.info = SolveInfo()
        x: np.ndarray | None = None
        Z = self._eye
        eps = self.regularization
        last = len(levels) - 1
        for k, lev in enumerate(levels):
            act = lev.active
            if (not act.any() and k != last) or Z.shape[1] == 0:
                self.info.iterations.append(0)
                self.info.residuals.append(0.0)
                continue
            A, b, w = lev.A[act], lev.b[act], lev.w[act]
            if x is None:
                Aw = A.T * w
                x = self.backend.solve(k, Aw @ A + eps * self._eye, -(Aw @ b), np.zeros((0, n)),
                                       np.zeros(0), cons)
                AZ = A
            else:
                AZ = A @ Z
                Aw = AZ.T * w
                H = Aw @ AZ + eps * np.eye(Z.shape[1])
                g = -(Aw @ (b - A @ x)) + eps * (Z.T @ x)
                x = x + Z @ self._subproblem(k, H, g, x, Z, cons)
            if not np.all(np.isfinite(x)):
                raise NoSolutionFound(f"level {k}: the solver returned a non-finite solution",
                                      level=k, status="nan")
            # the next levels start from a point exactly inside the box
            np.clip(x, lb, ub, out=x)
            self.info.iterations.append(self.backend.last_iterations)
            r = A @ x - b
            self.info.residuals.append(float(np.sqrt(np.sum(w * r * r))))
            if AZ.shape[0]:
                Z = Z @ _null_space(AZ, self.rank_tol)
        if x is None:
            x = np.clip(np.zeros(n), lb, ub)
        if Z.shape[1] and (self.min_norm == "always" or self.min_norm == "auto"):
            m = Z.shape[1]
            x = x + Z @ self._subproblem(len(levels), np.eye(m), Z.T @ x, x, Z, cons)
            if not np.all(np.isfinite(x)):
                raise NoSolutionFound("minimum-norm stage: non-finite solution",
                                      level=len(levels), status="nan")
            np.clip(x, lb, ub, out=x)
        return x


def _interval_qp(h: float, g: float, r: np.ndarray, lo: np.ndarray, up: np.ndarray) -> float:
    """Exact ``argmin 1/2 h z^2 + g z`` s.t. ``lo <= r z <= up`` (``z = 0`` feasible).

    A one-dimensional level (a 7-DOF arm under a full 6-D EE task leaves one
    null-space direction) is an interval: solved exactly, with no iterative
    solver and none of its tolerance (``ε/σ²``-level accuracy instead of the
    solver's ``eps_abs/σ²``).
    """
    zlo, zhi = -np.inf, np.inf
    pos, neg = r > 1e-12, r < -1e-12
    if pos.any():
        zlo = max(zlo, float(np.max(lo[pos] / r[pos])))
        zhi = min(zhi, float(np.min(up[pos] / r[pos])))
    if neg.any():
        zlo = max(zlo, float(np.max(up[neg] / r[neg])))
        zhi = min(zhi, float(np.min(lo[neg] / r[neg])))
    zlo, zhi = min(zlo, 0.0), max(zhi, 0.0)   # z = 0 is feasible, up to rounding
    return float(np.clip(-g / h, zlo, zhi))


def _null_space(M: np.ndarray, rank_tol: float) -> np.ndarray:
    """Orthonormal basis (cols, k) of the null space of ``M`` (relative SVD threshold)."""
    _, s, Vt = np.linalg.svd(M, full_matrices=True)
    rank = int(np.sum(s > rank_tol * s[0])) if len(s) and s[0] > 0 else 0
    return Vt[rank:].T
