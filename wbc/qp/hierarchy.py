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
(:func:`_interval_qp`).  Every other level is a QP whose unconstrained optimum
is tried first (a Cholesky solve, :func:`_unconstrained`): when it satisfies
the hard constraints it is the QP's exact answer, and the backend runs only
where a constraint binds (or would).  If the backend
fails on a lower level even from a cold start, that level is skipped this tick
(``z = 0``: the levels above are kept) and :attr:`SolveInfo.skipped` says so.

``ε`` (``regularization``, 1e-10 by default) keeps every Hessian positive
definite; it is tiny, so the levels stay strict (its bias is ``ε/σ²`` for a
task singular value ``σ``).

Free directions.  A level whose rows leave directions free (the EE pose task's
one null direction on a 7-DOF arm) has Hessian eigenvalues of only ``ε`` there.
Where the QP backend solves it, an iterative solver crawls along them: each
ProxQP iteration closes ``ε / (ε + ρ)`` of the gap along an eigenvalue ``ε``
(``ρ`` its proximal parameter, 1e-6), so when a bound makes the free direction
move, 200 iterations were not enough (issue 21: the tick held position on a
reachable state).  Those directions are the lower levels' to settle: they solve
in ``x* + Z z``, ``Z`` spanning exactly them, and the minimum-norm stage after
them.  So, where a later stage re-decides a level's free directions, the level
is posed with the curvature ``μ N N^T`` added along them (``N`` their
orthonormal basis, ``μ = free_curvature`` times the largest diagonal entry of
the level's Hessian, 1e-6 by default): the QP is well conditioned, and the
level's own task value is unchanged, except where a bound couples a free
direction with the task's, where it is optimal to ``O(μ / σ²)`` (1e-6 of the
task's scale).  A level left to ``ε`` (the last, with no minimum-norm stage
after it) keeps its ``ε`` alone.

Where the first level's least-motion optimum (the closed form above) leaves
the box, its curvature is centred on the box, not on ``x = 0``: it and its
``ε`` are centred on ``c_N = N N^T c`` (``c`` the centre of ``[lb, ub]``, 0
where a bound is infinite, clipped into the box), i.e. the level is solved in
``y = x - c_N``, which leaves its rows' values unchanged (``A c_N = 0``); then,
within the set of its optima (``x* + N z`` in the box), its free directions
are settled at least motion, ``min |x* + N z|²`` (the minimum-norm stage's
QP; one free direction: an interval), which is what the levels below start
from and what ``Constraints.below`` measures how far the first level went by.
Where that optimum is inside the box it is the answer either way, and where
the box is symmetric about 0 (velocity limits) ``c_N = 0``: nothing changes
there.  A joint acceleration limit centres the box on the previous command
(:mod:`wbc.limits.joint_acceleration`): with the curvature ``λ_max²`` centred on
0, the avoidance's running self-motion (1.2 rad/s) was pulled against the
box, whose faces couple it with the task, and the level traded its task for
it: the EE pose task's residual reached 120 mm/s with no bound active at the
command, the EE 7.4 mm off (an obstacle from below at 0.7 m/s, partner 1);
centred, the residual is 0 and the EE 1.9 mm off.

Near-singular directions (singularity-robust damped least squares; Nakamura &
Hanafusa 1986, Maciejewski & Klein 1988, Chiaverini 1997). The rank test
(``rank_tol``, relative) decides which directions a level fixes; a direction
it fixes can still be nearly singular: a repulsion row ``n^T J_o Z`` of norm
0.005 m/rad under the EE task passes it, and its exact least-squares answer
``z = b / σ`` is 200 times the row's speed, flipping sign as ``σ`` passes
through zero. So each level's *projected* rows ``M = A Z`` (``Z`` the null
space of the levels above; the level's own rows on the first level; its tasks'
rows stacked, unweighted: the geometry decides, not the weights) are damped
where they are near-singular: with ``M = U diag(σ) V^T``, every singular value
``σ_i < σ_0`` (``damping_threshold``) of the directions the level fixes gets
the Tikhonov term ``λ_i² = λ_max² (1 - (σ_i/σ_0)²)`` (``λ_max`` =
``damping_max``) along its own direction ``v_i`` only: the level's Hessian
gains ``Σ λ_i² v_i v_i^T``, so an unconstrained level of weight 1 gives ``z =
V diag(σ/(σ² + λ²)) U^T b``, the damped least squares of the near-singular
directions (a task of weight ``w`` alone: ``λ²/w``), and exactly the undamped
(A26-A28) answer where every ``σ_i >= σ_0``. Unweighted, so a light task in a
soft level (a posture of weight 1e-6 as a regulariser, placo's way) is not
mistaken for a singular one. The damping is restricted to the near-singular
directions, not added to the whole level (``λ² I``), so that a level that is
singular in one direction (the elbow's, or a repulsion row along an axis it
cannot move) keeps its well-conditioned directions exact (strict priority is
not traded there) and the closed forms of the tests stay exact away from a
singularity. The gain ``σ/(σ² + λ²)`` is continuous in ``σ``, equal to
``1/σ_0`` at ``σ_0``, at most ``1/σ_0`` for ``λ_max >= σ_0/√2``, and
``σ/λ_max²`` near 0: the command stays bounded and turns smoothly where a row
changes sign. Units: ``σ`` of a row in its own units per rad/s (m/rad for the
EE position and the repulsion, 1 for orientation and posture rows). Defaults
``σ_0 = 0.05``, ``λ_max = 0.1`` (``solver: {damping_threshold: ...,
damping_max: ...}`` in a stack YAML; 0 turns it off). The null-space basis
handed to the levels below is the exact one (the damped direction is this
level's, not theirs).

Where a level's QP runs (a bound binds), its free directions ``N`` (the
lower levels', ``σ = 0`` in this level) get the curvature ``max(μ, λ_max²)``
of "Free directions" above, the damping of ``σ = 0``: a bound that couples
them with the task makes the active face near-singular (a velocity-saturated
elbow and the self-motion: the first level then moved 2.5 rad/s along ``N``,
flipping sign every tick, on a reach toward the workspace edge), and the
level no longer buys a residual of ``σ_face t`` with a motion ``t`` there.

Minimum norm: directions that no level fixes are settled by a last,
well-conditioned stage ``min 1/2 |x* + Z z|^2`` under the hard constraints.
``min_norm="auto"`` runs it when the last level has fewer rows than the
directions the levels above left free (so some direction is certainly left):
rank-deficient rows beyond that are left to ``ε``.  ``"always"`` checks the
rank every tick; ``"never"`` skips the stage.  On the paper's two-level
stack with no active limit the result is exactly (A28) at β = 0 and β = 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg.lapack import dgesdd as _dgesdd
from scipy.linalg.lapack import dposv as _dposv
from scipy.linalg.lapack import dpotrf as _dpotrf

from wbc.errors import NoSolutionFound
from wbc.qp.backends import Backend, make_backend

#: ``σ_0`` and ``λ_max`` of the near-singular damping (module docstring)
DAMPING_THRESHOLD = 0.05
DAMPING_MAX = 0.1


class Level:
    """One priority level: blocks of rows ``A x ≈ b`` with weights ``w > 0``.

    ``Level(A, b, w)`` is one block (``w`` a scalar or one weight per row; rows
    of weight 0 are dropped); ``Level(parts=[(A, b, w, G), ...])`` several, as
    the stack builds them every tick without stacking (every ``w`` must then be
    > 0: leave out rows that do not count).  ``G`` is ``A^T A`` when the caller
    has it (a constant Jacobian), else None.
    """

    __slots__ = ("parts", "svd")

    def __init__(self, A: np.ndarray | None = None, b: np.ndarray | None = None,
                 w: float | np.ndarray = 1.0,
                 parts: list[tuple[np.ndarray, np.ndarray, float | np.ndarray,
                                   np.ndarray | None]] | None = None
                 ) -> None:
        #: ``(U, s, Vt)`` of this level's single block ``A``, when the caller already
        #: has it (used only for the first level solved; see ``_first_level``)
        self.svd: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        if parts is not None:
            self.parts = parts
            return
        self.parts = []
        if A is None or b is None or A.shape[0] == 0:
            return
        if np.ndim(w):
            keep = np.asarray(w) > 0.0
            if not keep.all():
                A, b, w = A[keep], b[keep], np.asarray(w)[keep]
            if A.shape[0] == 0:
                return
        elif not w > 0:
            return
        self.parts = [(A, b, w, None)]

    @property
    def rows(self) -> int:
        return sum(p[0].shape[0] for p in self.parts)

    @property
    def A(self) -> np.ndarray:
        return np.vstack([p[0] for p in self.parts]) if self.parts else np.zeros((0, 0))

    @property
    def b(self) -> np.ndarray:
        return np.concatenate([p[1] for p in self.parts]) if self.parts else np.zeros(0)

    @property
    def w(self) -> np.ndarray:
        return (np.concatenate([np.broadcast_to(p[2], (p[0].shape[0],)) for p in self.parts])
                if self.parts else np.zeros(0))


@dataclass
class Constraints:
    """Hard constraints: box ``lb <= x <= ub`` and rows ``l <= C x <= u``.

    ``lb_low``, ``ub_low`` (optional, inside ``[lb, ub]``): the box the levels
    below the first keep to, unless the levels above have already gone further:
    a level after the first solves within ``[min(lb_low, x), max(ub_low, x)]``,
    ``x`` the solution of the levels above (a joint's range reserved for the
    first level: :class:`wbc.limits.joint_position.JointPositionLimit`'s
    ``reserve``).  ``x`` lies in the box and in the levels above's solution set,
    so every level stays feasible."""

    lb: np.ndarray | None
    ub: np.ndarray | None
    C: np.ndarray | None = None
    l: np.ndarray | None = None
    u: np.ndarray | None = None
    #: the caller has checked ``lb <= ub`` (the solver then skips that check)
    checked: bool = False
    lb_low: np.ndarray | None = None
    ub_low: np.ndarray | None = None

    @property
    def n_in(self) -> int:
        return 0 if self.C is None else self.C.shape[0]

    def below(self, x: np.ndarray) -> Constraints:
        """The constraints of a level after the first, from the solution ``x`` of
        the levels above (the class docstring)."""
        if self.lb_low is None:
            return self
        return Constraints(np.minimum(self.lb_low, x), np.maximum(self.ub_low, x), self.C,
                           self.l, self.u, checked=True)


@dataclass
class SolveInfo:
    """Diagnostics of the last solve (iterations and residuals only with
    ``HierarchicalSolver.diagnostics``)."""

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
        free_curvature: ``μ`` of the module docstring, relative to the largest
            diagonal entry of a level's Hessian (0 disables it).
        damping_threshold: ``σ_0`` of the module docstring, "Near-singular
            directions" (row units per rad/s; 0 disables the damping).
        damping_max: ``λ_max`` of the module docstring (same units).
        settings: backend settings (tolerances, iteration limits).
    """

    def __init__(self, n: int, backend: str = "proxsuite", regularization: float = 1e-10,
                 min_norm: str = "auto", rank_tol: float = 1e-9, free_curvature: float = 1e-6,
                 damping_threshold: float = DAMPING_THRESHOLD, damping_max: float = DAMPING_MAX,
                 **settings: float) -> None:
        if not regularization > 0:
            raise ValueError(f"regularization must be > 0, got {regularization}")
        for nm, v in (("damping_threshold", damping_threshold), ("damping_max", damping_max)):
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{nm} must be finite and >= 0, got {v}")
        self.damping_threshold = float(damping_threshold)
        self.damping_max = float(damping_max)
        if not (math.isfinite(free_curvature) and free_curvature >= 0):
            raise ValueError(f"free_curvature must be finite and >= 0, got {free_curvature}")
        self.free_curvature = float(free_curvature)
        if min_norm not in ("auto", "always", "never"):
            raise ValueError(f"min_norm must be 'auto', 'always' or 'never', got {min_norm!r}")
        self.n = n
        self.regularization = float(regularization)
        self.min_norm = min_norm
        self.rank_tol = float(rank_tol)
        self.backend_name = backend
        self.backend: Backend = make_backend(backend, n, **settings)
        self.info = SolveInfo()
        #: record per-level iterations and residuals in :attr:`info` (costs a little)
        self.diagnostics = False
        self._eps_eye = self.regularization * np.eye(n)
        self._no_eq = np.zeros((0, n))
        self._no_e = np.zeros(0)

    def reset(self) -> None:
        """Forget the backend's warm starts: the next solve starts cold, as a new solver."""
        self.backend.reset()

    def _subproblem(self, k: int, H: np.ndarray, g: np.ndarray, x: np.ndarray, Z: np.ndarray,
                    cons: Constraints) -> np.ndarray:
        """Solve ``min 1/2 z^T H z + g^T z`` s.t. the hard constraints on ``x + Z z``."""
        m = Z.shape[1]
        if cons.n_in:
            R = np.vstack([Z, cons.C @ Z])
            Cx = cons.C @ x
            lo_ = np.concatenate([cons.lb - x, cons.l - Cx])
            up_ = np.concatenate([cons.ub - x, cons.u - Cx])
        else:
            R, lo_, up_ = Z, cons.lb - x, cons.ub - x
        if m == 1:
            return np.array([_interval_qp(H[0, 0], g[0], R[:, 0], lo_, up_)])
        z = _unconstrained(H, g)
        if z is not None:
            Rz = R @ z
            if bool(((Rz >= lo_) & (Rz <= up_)).all()):   # no constraint binds: exact
                self.backend.last_iterations = 0
                return z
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

    def _damp(self, H: np.ndarray, blocks: list[tuple[np.ndarray, np.ndarray | None]]
              ) -> None:
        """Add ``Σ λ_i² v_i v_i^T`` to ``H`` (the level's Hessian so far) in place
        over the near-singular directions of the level's rows ``M = [A]``,
        unweighted (``blocks``: each ``(A, G)`` in the level's own variables,
        ``G = A^T A`` when the caller has it; module docstring, "Near-singular
        directions")."""
        s0, lmax = self.damping_threshold, self.damping_max
        if not (s0 > 0 and lmax > 0):
            return
        m = H.shape[0]
        if m == 1:   # one free direction: σ is the column's norm
            sig2 = 0.0
            for A, _ in blocks:
                sig2 += float(np.sum(A[:, 0] * A[:, 0]))
            sig = math.sqrt(sig2)
            if 0.0 < sig < s0:
                H[0, 0] += lmax * lmax * (1.0 - sig2 / (s0 * s0))
            return
        rows = sum(A.shape[0] for A, _ in blocks)
        if rows >= m:   # every σ² >= σ_0² (the common case) when M^T M - σ_0² I is PD
            T = -(s0 * s0) * np.eye(m)
            for A, G in blocks:
                T += A.T @ A if G is None else G
            _, info = _dpotrf(T)
            if info == 0:
                return
        _, s, Vt = _svd(blocks[0][0] if len(blocks) == 1 else np.vstack([A for A, _ in blocks]))
        r = int(np.sum(s > self.rank_tol * s[0])) if len(s) and s[0] > 0 else 0
        _add_damping(H, s, Vt, r, s0, lmax)

    def _free_curvature(self, H: np.ndarray, N: np.ndarray) -> None:
        """Add ``μ N N^T`` to ``H`` in place (module docstring, "Free directions"),
        ``μ`` at least ``λ_max²`` while the damping is on ("Near-singular
        directions": the damping of a direction of ``σ = 0``)."""
        fd = self.damping_max * self.damping_max if self.damping_threshold > 0 else 0.0
        if N.shape[1] and (self.free_curvature > 0 or fd > 0):
            H += max(self.free_curvature * float(np.max(np.diag(H))), fd) * (N @ N.T)

    def _first_level(self, k: int, lev: Level, cons: Constraints, need_null: bool,
                     reused: bool) -> tuple[np.ndarray, np.ndarray | None, bool]:
        """The first level solved, in the whole space; the null-space basis of
        its rows when it comes for free (``need_null``) or when the QP backend
        runs and a later stage re-decides its free directions (``reused``: the
        backend then gets them with ``μ``, see the module docstring); and
        whether the level was posed centred on the box.

        A level of one block whose rows leave directions free (fewer rows than
        variables: the EE pose task above the paper's level 2) is solved first
        without limits from the SVD the next level needs anyway,
        ``x = V diag(s/(s² + ε)) U^T b``, the exact regularised least-squares
        optimum; if that point is inside the hard constraints it is the QP's
        answer, and the QP backend runs only when a limit would be violated.
        Any other first level tries the unconstrained optimum of its QP the same
        way (:func:`_unconstrained`).  Where that least-motion point is outside
        and the levels below reuse the null space, the level is posed centred on
        the box (module docstring, "Free directions"), and the third value says
        so: :meth:`solve` then settles its free directions at least motion.
        """
        parts = lev.parts
        n = self.n
        eps = self.regularization
        A0, b0, w0, _ = parts[0]
        svd_tried = need_null and len(parts) == 1 and A0.shape[0] < n and type(w0) is float
        centred = False
        if svd_tried:
            U, s, Vt = lev.svd if lev.svd is not None else _svd(A0)
            r = int(np.sum(s > self.rank_tol * s[0])) if len(s) and s[0] > 0 else 0
            N = Vt[r:].T
            lam2 = _lambda2(s[:r], self.damping_threshold, self.damping_max)
            c = eps / w0 if lam2 is None else (eps + lam2) / w0
            x = Vt[:r].T @ ((U[:, :r].T @ b0) * (s[:r] / (s[:r] * s[:r] + c)))
            if _inside(x, cons):   # (the least motion among the optima: centring changes nothing)
                self.backend.last_iterations = 0
                return x, N, False
            cN = _free_centre(N, cons)   # (svd_tried: levels below reuse N)
            if cN is not None:
                x += cN
                centred = True
                if _inside(x, cons):
                    self.backend.last_iterations = 0
                    return x, N, True
        else:
            N = None
            cN = None
        H = self._eps_eye.copy()
        g = np.zeros(n)
        for A, b, w, G in parts:
            unit = type(w) is float and w == 1.0
            if G is not None:            # A^T A given (constant Jacobian)
                H += G if unit else w * G
                g -= A.T @ (b if unit else w * b)
            elif unit:                   # the common unweighted block
                H += A.T @ A
                g -= A.T @ b
            else:
                Aw = A.T * w
                H += Aw @ A
                g -= Aw @ b
        if svd_tried:    # (the SVD's point was outside: the same damping in the QP)
            if lam2 is not None:
                _add_damping(H, s, Vt, r, self.damping_threshold, self.damping_max)
        else:
            self._damp(H, [(A, G) for A, _, _, G in parts])
        if reused:
            if N is None:
                N = null_space(parts[0][0] if len(parts) == 1 else np.vstack([p[0] for p in parts]),
                               self.rank_tol)
            self._free_curvature(H, N)
            if not svd_tried:
                cN = _free_centre(N, cons)
            if cN is not None:   # (the QP in y = x - c_N: H c_N = (ε + μ) c_N)
                g -= H @ cN
                centred = True
        if not svd_tried:   # (after the SVD's point: the same point, already outside)
            x = _unconstrained(H, g)
            if x is not None and cN is not None and _inside(x - cN, cons):
                self.backend.last_iterations = 0   # (the uncentred optimum is inside: as above)
                return x - cN, N, False
            if x is not None and _inside(x, cons):
                self.backend.last_iterations = 0
                return x, N, centred
        x = self.backend.solve(k, H, g, self._no_eq, self._no_e, cons)
        return x, N, centred

    def solve(self, levels: list[Level], cons: Constraints) -> np.ndarray:
        """Solve the stack; raise :class:`NoSolutionFound` if the first level fails.

        ``cons.lb`` / ``cons.ub`` may be infinite where a variable is unbounded.
        """
        n = self.n
        lb, ub = cons.lb, cons.ub
        # proxsuite does not report crossed bounds (it returns a point between them)
        if not cons.checked and (lb > ub).any():
            bad = np.flatnonzero(lb > ub)
            raise NoSolutionFound(
                f"hard bounds conflict on variable(s) {bad.tolist()}: "
                f"lb={lb[bad].tolist()} > ub={ub[bad].tolist()}", level=0, status="infeasible")
        info = self.info
        if info.skipped or info.iterations:
            info = self.info = SolveInfo()
        x: np.ndarray | None = None
        Z: np.ndarray | None = None          # None: the whole space (identity)
        free = n                             # dimension of the space left to lower levels
        eps = self.regularization
        last = len(levels) - 1
        for k, lev in enumerate(levels):
            parts = lev.parts
            if not parts or free == 0:
                continue
            rows = lev.rows
            # the space left free: needed by the levels below, and by the last
            # stage when fewer rows than free directions were given
            reused = k != last or (self.min_norm == "auto" and rows < free) \
                or self.min_norm == "always"
            if Z is None:
                x, N, centred = self._first_level(k, lev, cons, k != last, reused)
                AZs = [p[0] for p in parts]
                if centred:   # its free directions at least motion ("Free directions")
                    np.minimum(np.maximum(x, lb, out=x), ub, out=x)
                    x = x + N @ self._subproblem(len(levels) + 1, np.eye(N.shape[1]), N.T @ x,
                                                 x, N, cons)
            else:
                H = np.full((1, 1), eps) if free == 1 else eps * np.eye(free)
                g = eps * (Z.T @ x)
                AZs = []
                for A, b, w, _ in parts:
                    AZ = A @ Z
                    Aw = AZ.T * w
                    H += Aw @ AZ
                    g -= Aw @ (b - A @ x)
                    AZs.append(AZ)
                self._damp(H, [(AZ, None) for AZ in AZs])
                N = None
                if reused:
                    N = null_space(AZs[0] if len(AZs) == 1 else np.vstack(AZs), self.rank_tol)
                    if free > 1:   # (a single free direction is solved exactly)
                        self._free_curvature(H, N)
                x = x + Z @ self._subproblem(k, H, g, x, Z, cons.below(x))
            # the next levels start from a point exactly inside the box
            np.minimum(np.maximum(x, lb, out=x), ub, out=x)
            if not math.isfinite(x.sum()):
                raise NoSolutionFound(f"level {k}: the solver returned a non-finite solution",
                                      level=k, status="nan")
            if self.diagnostics:
                info.iterations.append(self.backend.last_iterations)
                info.residuals.append(float(np.sqrt(sum(
                    np.sum(w * (A @ x - b) ** 2) for A, b, w, _ in parts))))
            if reused:
                if N is None:
                    M = AZs[0] if len(AZs) == 1 else np.vstack(AZs)
                    N = null_space(M, self.rank_tol)
                Z = N if Z is None else Z @ N
                free = Z.shape[1]
            else:
                free = 0
        below = cons
        if x is None:
            x = np.minimum(np.maximum(np.zeros(n), lb), ub)
            Z, free = np.eye(n), n
        else:                                # (a level was solved: this is a level below it)
            below = cons.below(x)
        if free and self.min_norm != "never":
            x = x + Z @ self._subproblem(len(levels), np.eye(free), Z.T @ x, x, Z, below)
            if not np.isfinite(x).all():
                raise NoSolutionFound("minimum-norm stage: non-finite solution",
                                      level=len(levels), status="nan")
            np.minimum(np.maximum(x, lb, out=x), ub, out=x)
        return x


def _inside(x: np.ndarray, cons: Constraints) -> bool:
    """Whether ``x`` satisfies the hard constraints (box and rows)."""
    return bool(((x >= cons.lb) & (x <= cons.ub)).all()) and (
        not cons.n_in or bool(((cons.C @ x >= cons.l) & (cons.C @ x <= cons.u)).all()))


def _free_centre(N: np.ndarray, cons: Constraints) -> np.ndarray | None:
    """``c_N = N N^T c``, the centre ``c`` of the box ``[lb, ub]`` (0 where a
    bound is infinite, clipped into the box) in the free directions ``N`` of the
    first level (module docstring, "Free directions"); None when it is 0."""
    lb, ub = cons.lb, cons.ub
    fin = np.isfinite(lb) & np.isfinite(ub)
    c = np.where(fin, 0.5 * (np.where(fin, lb, 0.0) + np.where(fin, ub, 0.0)),
                 np.minimum(np.maximum(0.0, lb), ub))
    if not N.shape[1] or not c.any():
        return None
    return N @ (N.T @ c)


def _interval_qp(h: float, g: float, r: np.ndarray, lo: np.ndarray, up: np.ndarray) -> float:
    """Exact ``argmin 1/2 h z^2 + g z`` s.t. ``lo <= r z <= up`` (``z = 0`` feasible).

    A one-dimensional level (a 7-DOF arm under a full 6-D EE task leaves one
    null-space direction) is an interval: solved exactly, with no iterative
    solver and none of its tolerance.  A handful of rows: plain Python floats
    are faster here than numpy's per-call overhead.
    """
    zlo, zhi = -math.inf, math.inf
    for ri, li, ui in zip(r.tolist(), lo.tolist(), up.tolist(), strict=True):
        if ri > 1e-12:
            a, b = li / ri, ui / ri
        elif ri < -1e-12:
            a, b = ui / ri, li / ri
        else:
            continue
        if a > zlo:
            zlo = a
        if b < zhi:
            zhi = b
    zlo, zhi = min(zlo, 0.0), max(zhi, 0.0)   # z = 0 is feasible, up to rounding
    z = -float(g) / float(h)
    return zlo if z < zlo else (zhi if z > zhi else z)


def _lambda2(sig: np.ndarray, s0: float, lmax: float) -> np.ndarray | None:
    """``λ_i² = λ_max² (1 - (σ_i/σ_0)²)`` where ``σ_i < σ_0``, else 0; None when
    no ``σ_i`` is below ``σ_0`` (or the damping is off)."""
    if not (s0 > 0 and lmax > 0) or not len(sig) or sig[-1] >= s0:
        return None
    return np.where(sig < s0, (lmax * lmax) * (1.0 - (sig / s0) ** 2), 0.0)


def _add_damping(H: np.ndarray, sig: np.ndarray, Vt: np.ndarray, r: int, s0: float,
                 lmax: float) -> None:
    """``H += Σ_{i<r, σ_i<σ_0} λ_i² v_i v_i^T`` (``sig`` descending, ``Vt`` its
    right singular vectors as rows, ``r`` the rank)."""
    lam2 = _lambda2(sig[:r], s0, lmax)
    if lam2 is None:
        return
    j = int(np.argmax(lam2 > 0))      # the first damped one (sig descending)
    V = Vt[j:r]
    H += (V.T * lam2[j:]) @ V


def _unconstrained(H: np.ndarray, g: np.ndarray) -> np.ndarray | None:
    """``argmin 1/2 x^T H x + g^T x`` for a positive definite ``H`` (every level's
    Hessian holds ``ε I``), by LAPACK's Cholesky solve ``dposv`` straight from
    scipy; None when the factorisation fails (a non-finite ``H``)."""
    _, x, info = _dposv(H, -g)
    return x if info == 0 else None


def _svd(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``U, s, Vt`` (full matrices) by LAPACK's ``dgesdd`` straight from scipy:
    half the call overhead of ``np.linalg.svd`` on the 6 x 7 matrices of a tick."""
    U, s, Vt, info = _dgesdd(M)
    if info != 0:  # pragma: no cover - LAPACK did not converge
        U, s, Vt = np.linalg.svd(M, full_matrices=True)
    return U, s, Vt


def _null_from_svd(s: np.ndarray, Vt: np.ndarray, rank_tol: float) -> np.ndarray:
    """The rows of ``Vt`` past the rank (singular values above ``rank_tol s_0``), as columns."""
    rank = int(np.sum(s > rank_tol * s[0])) if len(s) and s[0] > 0 else 0
    return Vt[rank:].T


def null_space(M: np.ndarray, rank_tol: float = 1e-9) -> np.ndarray:
    """Orthonormal basis (cols, k) of the null space of ``M`` (relative SVD threshold)."""
    if M.shape[0] == 0:
        return np.eye(M.shape[1])
    _, s, Vt = _svd(M)
    return _null_from_svd(s, Vt, rank_tol)


class NullSpace:
    """The null space of a stacked Jacobian ``M`` (rows x nv), computed on first
    use by one SVD and kept: :attr:`basis` for a task's null-space reasoning
    (the repulsion's rank test, A20-A21), :attr:`svd` for the solver, which
    reuses it for the level whose rows ``M`` are (:attr:`Level.svd`).  The
    rank is the number of singular values above ``rank_tol`` times the largest."""

    __slots__ = ("M", "rank_tol", "_svd", "_basis")

    def __init__(self, M: np.ndarray, rank_tol: float = 1e-9) -> None:
        if M.ndim != 2 or M.shape[0] == 0:
            raise ValueError(f"NullSpace takes a matrix with rows, got shape {M.shape}")
        self.M = M
        self.rank_tol = float(rank_tol)
        self._svd: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._basis: np.ndarray | None = None

    @property
    def svd(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(U, s, Vt)`` of ``M`` (full matrices)."""
        if self._svd is None:
            self._svd = _svd(self.M)
        return self._svd

    @property
    def basis(self) -> np.ndarray:
        """Orthonormal basis (nv, k) of the null space of ``M``."""
        if self._basis is None:
            _, s, Vt = self.svd
            self._basis = _null_from_svd(s, Vt, self.rank_tol)
        return self._basis
