"""wbc.qp.NullSpace: the higher levels' null space a task reads (A20-A21's rank
test), the SVD behind it the solver reuses; both against independent references."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from wbc.qp import NullSpace, null_space
from wbc.tasks import TickContext


def _rank_deficient(rng: np.random.Generator, rows: int, n: int, rank: int) -> np.ndarray:
    return rng.standard_normal((rows, rank)) @ rng.standard_normal((rank, n))


@pytest.mark.parametrize(("rows", "rank"), [(6, 6), (6, 4), (3, 3), (9, 5)])
def test_basis_spans_the_null_space(rows: int, rank: int) -> None:
    rng = np.random.default_rng(rows * 10 + rank)
    M = _rank_deficient(rng, rows, 7, rank)
    Z = NullSpace(M).basis
    ref = scipy.linalg.null_space(M, rcond=1e-9)    # an independent SVD
    assert Z.shape == ref.shape == (7, 7 - rank)
    np.testing.assert_allclose(Z.T @ Z, np.eye(7 - rank), atol=1e-12)   # orthonormal
    np.testing.assert_allclose(M @ Z, 0.0, atol=1e-10)
    np.testing.assert_allclose(Z @ Z.T, ref @ ref.T, atol=1e-10)         # the same subspace
    np.testing.assert_array_equal(Z, null_space(M, 1e-9))                # the function's


def test_rank_tol_is_relative_to_the_largest_singular_value() -> None:
    M = 1e4 * np.diag([2.0, 1.0, 1e-6, 0.0])[:3]       # singular values 2e4, 1e4, 1e-2
    assert NullSpace(M, 1e-9).basis.shape == (4, 1)    # 1e-2 / 2e4 above 1e-9: kept
    assert NullSpace(M, 1e-5).basis.shape == (4, 2)    # below 1e-5 (not 1e-2 > 1e-5 absolute)
    assert NullSpace(np.zeros((2, 3))).basis.shape == (3, 3)


def test_one_svd_shared_and_kept() -> None:
    M = _rank_deficient(np.random.default_rng(0), 6, 7, 6)
    ns = NullSpace(M)
    U, s, Vt = ns.svd
    assert ns.svd is ns.svd and ns.basis is ns.basis
    np.testing.assert_allclose(U[:, :6] * s @ Vt[:6], M, atol=1e-12)
    np.testing.assert_array_equal(ns.basis, Vt[6:].T)
    with pytest.raises(ValueError, match="rows"):
        NullSpace(np.zeros((0, 7)))


def test_tick_context_gives_the_higher_levels_null_space() -> None:
    J = _rank_deficient(np.random.default_rng(1), 6, 7, 6)
    ctx = TickContext(0.01, higher_jacobian=J)
    np.testing.assert_array_equal(ctx.higher_null_space(), null_space(J))
    ctx.set_higher(J[:3])                                # the next level's: not the cached one
    np.testing.assert_array_equal(ctx.higher_null_space(), null_space(J[:3]))
    assert ctx.higher_null_space().shape == (7, 4)
    ctx.set_higher(None)
    assert ctx.higher is None
    with pytest.raises(ValueError, match="no levels above"):
        ctx.higher_null_space()
    assert not hasattr(ctx, "svd") and not hasattr(ctx, "_null")   # solver state in wbc.qp
