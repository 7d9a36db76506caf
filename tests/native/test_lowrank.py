"""The lower levels' low-rank solve (``src/hierarchy.hpp``: ``LowRankInverse``):
``H^-1`` of a level's Hessian that is ``c I`` plus a term of low rank, without
``H``'s Cholesky.  Two forms: the row space of a few rows (the whole body's CoM
and hand: ``H = eps I + Aᵀ W A + mu (I - Q Qᵀ)``) and the complement of a
selection (its posture of every joint below the free-flyer:
``H = eps I + w (S Z)ᵀ (S Z)`` with ``Z`` orthonormal).  Checked against numpy's
solve of the ``H`` built here (an independent reference) on well- and
ill-conditioned cases, the active set on that form against the KKT conditions
and against the Cholesky path, and on the whole body the engine with the form
against the engine with ``H``'s Cholesky (``set_lowrank(False)``)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.native.humanoid_ab import humanoid_ab
from tests.native.kkt import kkt_residual
from wbc.native import available

pytestmark = pytest.mark.skipif(not available(), reason="native extension not built")


def _rel_err(x: np.ndarray, ref: np.ndarray) -> float:
    return float(np.max(np.abs(x - ref)) / np.max(np.abs(ref)))


def _rows(rng, r: int, m: int, spread: float) -> np.ndarray:
    """r x m rows with singular values from 1 down to 1/spread (random bases)."""
    U, _ = np.linalg.qr(rng.standard_normal((r, r)))
    V, _ = np.linalg.qr(rng.standard_normal((m, r)))
    return U @ np.diag(np.geomspace(1.0, 1.0 / spread, r)) @ V.T


@pytest.mark.parametrize("spread, mu, per_row", [
    (1.0, 1e-2, False),     # well conditioned, the free curvature of the damping (lambda_max^2)
    (50.0, 1e-2, True),     # spread singular values, per-row weights
    (30.0, 0.0, False),     # no free curvature: the null space's eigenvalue is eps (cond ~1e10)
    (5.0, 3.7, True),       # mu above the rows' curvature
])
def test_rowspace_inverse_equals_the_plain_solve(spread: float, mu: float, per_row: bool):
    from wbc.native import _ext

    rng = np.random.default_rng(int(spread * 10 + mu * 100) + per_row)
    eps = 1e-10
    for _ in range(20):
        m = int(rng.integers(8, 30))
        r = int(rng.integers(1, min(8, m // 3) + 1))
        A = _rows(rng, r, m, spread) * rng.uniform(0.2, 5.0)
        wrow = rng.uniform(0.1, 10.0, r) if per_row else None
        w = float(rng.uniform(0.1, 10.0))
        W = np.diag(wrow) if per_row else w * np.eye(r)
        Q, _ = np.linalg.qr(A.T)            # an orthonormal basis of the rows (numpy's)
        H = eps * np.eye(m) + A.T @ W @ A + mu * (np.eye(m) - Q @ Q.T)
        Y = rng.standard_normal((m, 3))
        ref = np.linalg.solve(H, Y)
        out = _ext.lowrank_inverse("rowspace", A, wrow, w, eps, mu, Y)
        # backward stable: the error of any solve is ~ cond(H) x 1e-16
        cond = np.linalg.cond(H)
        assert _rel_err(out, ref) < 1e-14 * cond + 1e-13, (_rel_err(out, ref), cond)
        np.testing.assert_allclose(H @ out, Y, atol=1e-9 * np.abs(Y).max() * max(1.0, cond * 1e-6))


def _orthonormal(rng, n: int, m: int, near: int | None = None, gap: float = 0.0) -> np.ndarray:
    """An n x m orthonormal basis; ``near``: its first column within ``gap`` of e_near."""
    X = rng.standard_normal((n, m))
    if near is not None:
        X[:, 0] = gap * rng.standard_normal(n)
        X[near, 0] = 1.0
    Z, _ = np.linalg.qr(X)
    return Z


@pytest.mark.parametrize("gap", [None, 1e-2, 1e-4])
def test_complement_inverse_equals_the_plain_solve(gap):
    """H = eps I + w (S Z)ᵀ (S Z), S the rows of the identity at all but nc
    coordinates: the form assumes Zᵀ Z = I; here ``H`` is built from ``S Z``
    itself.  ``gap``: a direction of Z almost entirely in the left-out
    coordinates (C's largest singular value 1 - ~gap², H's smallest eigenvalue
    ~ w gap²): ill-conditioned."""
    from wbc.native import _ext

    rng = np.random.default_rng(0 if gap is None else int(-np.log10(gap)))
    eps = 1e-10
    for _ in range(20):
        n = int(rng.integers(16, 40))
        m = int(rng.integers(8, n - 6))
        nc = int(rng.integers(0, 7))
        comp = rng.choice(n, nc, replace=False)
        Z = _orthonormal(rng, n, m, near=None if gap is None or nc == 0 else int(comp[0]),
                         gap=gap or 0.0)
        sel = np.setdiff1d(np.arange(n), comp)
        w = float(rng.uniform(0.1, 10.0))
        SZ = Z[sel]
        H = eps * np.eye(m) + w * SZ.T @ SZ
        Y = rng.standard_normal((m, 2))
        ref = np.linalg.solve(H, Y)
        out = _ext.lowrank_inverse("complement", Z[comp], None, w, eps, 0.0, Y)
        cond = np.linalg.cond(H)
        assert _rel_err(out, ref) < 1e-14 * cond + 1e-13, (_rel_err(out, ref), cond, nc)


def test_complement_form_refuses_a_singular_inner_matrix():
    """C with a singular value 1 and no eps: (c/w) I - C Cᵀ singular, the form
    says so (the solver then takes H's Cholesky path)."""
    from wbc.native import _ext

    C = np.zeros((2, 9))
    C[0, 0] = 1.0
    assert _ext.lowrank_inverse("complement", C, None, 1.0, 0.0, 0.0, np.ones((9, 1))) is None


def test_active_set_on_the_complement_form_is_the_optimum():
    """A posture-like level with the box binding: the active set through the
    complement form satisfies the KKT conditions (computed here) and equals the
    active set on H's Cholesky (``exact_qp``)."""
    from wbc.native import _ext

    rng = np.random.default_rng(5)
    eps, solved, binding = 1e-10, 0, 0
    for _ in range(40):
        n, m, nc = 38, 21, 6
        Z = _orthonormal(rng, n, m)
        comp = rng.choice(n, nc, replace=False)
        sel = np.setdiff1d(np.arange(n), comp)
        w = 1.0
        H = eps * np.eye(m) + w * Z[sel].T @ Z[sel]
        g = rng.normal(size=m) * 3.0
        R = Z                                   # the box on x + Z z
        z0 = np.linalg.solve(H, -g)
        lo = -rng.uniform(0.05, 1.0, n)
        up = rng.uniform(0.05, 1.0, n)
        z = _ext.exact_qp_complement(Z[comp], eps, w, g, R, lo, up)
        if z is None:
            continue
        solved += 1
        viol, stat, sign, k = kkt_residual(H, g, R, lo, up, z)
        binding += k > 0 and np.any((R @ z0 < lo) | (R @ z0 > up))
        scale = 1.0 + float(np.max(np.abs(g)))
        assert viol < 1e-10 and stat < 1e-8 * scale and sign > -1e-8 * scale, (viol, stat, sign)
        z_chol = _ext.exact_qp(H, g, R, lo, up)
        assert z_chol is not None
        np.testing.assert_allclose(z, z_chol, atol=1e-9)
    assert solved >= 35 and binding >= 30


def test_whole_body_lowrank_equals_the_cholesky_path(root):
    """tasks/humanoid.yaml from the half-sitting posture with its joints moved
    at random (0.1 and 0.3 rad, inside their limits) and random hand targets:
    the limits bind on most levels.  The engine with the low-rank form (the
    default) against itself with H's Cholesky: the same exact optimum of every
    level, to rounding, on the ticks where neither ran proxsuite (the exact
    solve hands a degenerate active set to it, in either engine alike: the
    legs' rows of the feet's null basis are dependent); the form ran on every
    lower level, and the active set on it."""
    import wbc.native as native

    a, b, diffs, backend, n = humanoid_ab(root, lambda eng: eng.set_lowrank(False), 21)
    eng_a, eng_b = a._native._eng, b._native._eng
    assert eng_a.lowrank_solves() == 3 * n and eng_b.lowrank_solves() == 0
    assert eng_a.exact_solves > 100 and native.EXACT_QP_MIN_VARS == 8
    # (proxsuite as often with the form as without it: the degenerate sets are the states')
    assert abs(backend[0] - backend[1]) <= 3, backend
    assert len(diffs) >= 40
    assert max(diffs) < 1e-10, (np.median(diffs), max(diffs))
