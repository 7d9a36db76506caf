"""QP backends: proxsuite (dense, cached and warm-started) and qpsolvers' solvers.

Every backend solves ``min 1/2 x^T H x + g^T x`` s.t. ``E x = e``,
``lb <= x <= ub``, ``l <= C x <= u``, and raises :class:`NoSolutionFound` with
the backend's status when it cannot.
"""

from __future__ import annotations

import warnings
from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from wbc.errors import NoSolutionFound


class Backend(ABC):
    name = "backend"

    def __init__(self, n: int, **settings: Any) -> None:
        self.n = n
        self.settings = settings
        self.last_iterations = 0

    @abstractmethod
    def solve(self, level: int, H: np.ndarray, g: np.ndarray, E: np.ndarray, e: np.ndarray,
              cons: Any) -> np.ndarray:
        """Solve one level's QP; ``level`` keys warm starts and cached structures."""

    def reset(self) -> None:  # noqa: B027 - a no-op for backends that cache nothing
        """Forget cached QP objects and warm starts: the next solve starts cold."""


class ProxsuiteBackend(Backend):
    """proxsuite's dense ProxQP.  One QP object per (level, n, n_eq, n_in), created
    once with ``init`` and then ``update``-d and warm-started from its previous
    result every tick.  Box constraints use proxsuite's native box support."""

    name = "proxsuite"
    #: eps_abs 1e-9: a level whose rows leave directions free has Hessian
    #: eigenvalues of ``ε`` there, so a looser dual tolerance (1e-6: one
    #: warm-started iteration a tick instead of two, ~5 µs less) lets the
    #: solution drift by ~1e-4 rad/s in weakly conditioned directions.
    DEFAULTS = {"eps_abs": 1e-9, "eps_rel": 0.0, "max_iter": 200}

    def __init__(self, n: int, **settings: Any) -> None:
        super().__init__(n, **{**self.DEFAULTS, **settings})
        from wbc.qp.proxsuite_import import load

        self._proxqp = load()
        self._qps: dict[tuple[int, int, int, int, bool], Any] = {}
        self._solved = self._proxqp.QPSolverOutput.PROXQP_SOLVED

    def reset(self) -> None:
        self._qps.clear()

    def _new(self, n: int, n_eq: int, n_in: int, box: bool) -> Any:
        qp = self._proxqp.dense.QP(n, n_eq, n_in, box)
        s = qp.settings
        s.eps_abs = float(self.settings["eps_abs"])
        s.eps_rel = float(self.settings["eps_rel"])
        s.max_iter = int(self.settings["max_iter"])
        s.verbose = False
        return qp

    def solve(self, level, H, g, E, e, cons):
        n, n_in = H.shape[0], cons.n_in
        n_eq = 0 if E is None else E.shape[0]
        box = cons.lb is not None
        key = (level, n, n_eq, n_in, box)
        qp = self._qps.get(key)
        A = E if n_eq else None
        b = e if n_eq else None
        C = cons.C if n_in else None
        lo = cons.l if n_in else None
        up = cons.u if n_in else None
        lb, ub = cons.lb, cons.ub
        first = qp is None
        if first:
            qp = self._new(n, n_eq, n_in, box)
            if box:
                qp.init(H, g, A, b, C, lo, up, lb, ub)
            else:
                qp.init(H, g, A, b, C, lo, up)
            self._qps[key] = qp
        else:
            if box:
                qp.update(H, g, A, b, C, lo, up, lb, ub)
            else:
                qp.update(H, g, A, b, C, lo, up)
        qp.solve()
        if first:
            # warm starts only once a previous result exists (proxsuite 0.8 crashes
            # on WARM_START_WITH_PREVIOUS_RESULT before the first solve)
            qp.settings.initial_guess = self._proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        info = qp.results.info
        self.last_iterations = int(info.iter)
        if info.status != self._solved:
            # a failed warm start can poison the next tick: start this level afresh
            self._qps.pop(key, None)
            raise NoSolutionFound(f"level {level}: proxsuite returned {info.status.name} "
                                  f"after {info.iter} iterations (primal residual "
                                  f"{info.pri_res:.3g})", level=level, status=info.status.name)
        return qp.results.x.copy()


class QpsolversBackend(Backend):
    """Any solver of the ``qpsolvers`` package, by name; warm-started from the
    previous solution of the same level where the solver supports it."""

    DEFAULTS: dict[str, dict[str, Any]] = {
        "osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 100000, "polishing": True,
                 "verbose": False},
        "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0},
        "daqp": {},
    }

    def __init__(self, n: int, solver: str, **settings: Any) -> None:
        import qpsolvers

        if solver not in qpsolvers.available_solvers:
            raise ValueError(f"QP solver {solver!r} is not installed; available: "
                             f"{sorted(qpsolvers.available_solvers)}")
        super().__init__(n, **{**self.DEFAULTS.get(solver, {}), **settings})
        self.name = solver
        self._qpsolvers = qpsolvers
        self._x0: dict[int, np.ndarray] = {}
        self._sparse = solver in qpsolvers.sparse_solvers and solver not in qpsolvers.dense_solvers

    def reset(self) -> None:
        self._x0.clear()

    def solve(self, level, H, g, E, e, cons):
        G = h = None
        if E is not None and E.shape[0] == 0:
            E = None
        if cons.n_in:
            rows, rhs = [], []
            up, lo = cons.u, cons.l
            ku, kl = np.isfinite(up), np.isfinite(lo)
            if ku.any():
                rows.append(cons.C[ku])
                rhs.append(up[ku])
            if kl.any():
                rows.append(-cons.C[kl])
                rhs.append(-lo[kl])
            if rows:
                G, h = np.vstack(rows), np.concatenate(rhs)
        A = E
        b = e if E is not None else None
        x0 = self._x0.get(level)
        if self._sparse:
            from scipy import sparse

            H = sparse.csc_matrix(H)
            G = None if G is None else sparse.csc_matrix(G)
            A = None if A is None else sparse.csc_matrix(A)
        with warnings.catch_warnings():
            # osqp 1.1 warns that a default will change; qpsolvers handles failures
            warnings.simplefilter("ignore", PendingDeprecationWarning)
            x = self._qpsolvers.solve_qp(H, g, G, h, A, b, cons.lb, cons.ub, solver=self.name,
                                         initvals=x0, **self.settings)
        if x is None:
            self._x0.pop(level, None)
            raise NoSolutionFound(f"level {level}: {self.name} found no solution",
                                  level=level, status="failed")
        self._x0[level] = x
        self.last_iterations = -1
        return np.asarray(x, dtype=float)


#: backend names wbc knows besides every qpsolvers solver
BACKENDS = ("proxsuite",)


def available_backends() -> list[str]:
    import qpsolvers

    return ["proxsuite", *sorted(qpsolvers.available_solvers)]


def make_backend(name: str, n: int, **settings: Any) -> Backend:
    if name == "proxsuite":
        return ProxsuiteBackend(n, **settings)
    return QpsolversBackend(n, name, **settings)
