"""The levels' null basis kept as its chain of reflectors (``src/common.hpp``:
``NullBasis``): ``Z = P[:, o:]``, ``P`` the product of each level's QR
reflectors, never formed in the solve.  Its products (``Z y``, ``Zᵀ x``,
``A Z``, ``Z``'s rows) against numpy on the basis it forms (``dense()``), that
basis against numpy's SVD null space of the stacked rows (an independent
reference: the same subspace), and the basis level by level as the dense
path forms it (``Z Q``'s last columns); then the whole body's solve with the
chain against the solve with ``Z``'s entries (``set_null_chain(False)``), on
random states with the limits binding and the exact active set reading
``Z``'s rows."""

from __future__ import annotations

import numpy as np
import pytest

from tests.native.humanoid_ab import humanoid_ab
from wbc.native import available

pytestmark = pytest.mark.skipif(not available(), reason="native extension not built")


def _rows(rng, r: int, n: int, spread: float) -> np.ndarray:
    """r x n rows with singular values from 1 down to 1/spread (random bases)."""
    U, _ = np.linalg.qr(rng.standard_normal((r, r)))
    V, _ = np.linalg.qr(rng.standard_normal((n, r)))
    return U @ np.diag(np.geomspace(1.0, 1.0 / spread, r)) @ V.T


@pytest.mark.parametrize("n, sizes, spread, zero_tail", [
    (38, [12, 2, 3], 1.0, 0),      # the whole body: feet, CoM, hand
    (38, [12, 2, 3], 1.0, 20),     # the feet as they are: no torso, arms or head columns
    (38, [12, 2, 3], 300.0, 20),   # ill-conditioned blocks
    (14, [6, 2, 1], 30.0, 0),      # both arms
    (20, [3, 1, 4, 2], 10.0, 5),   # four levels
    (9, [1, 1], 1.0, 0),           # one row a level
])
def test_chain_products_equal_numpy_on_its_basis(n: int, sizes: list[int], spread: float,
                                                 zero_tail: int):
    """zero_tail: the first block's last columns zero (SmallQR's reflectors then
    end where its rows do: applied on fewer entries, the same basis)."""
    from wbc.native import _ext

    rng = np.random.default_rng(n * 10 + len(sizes) + int(spread) + zero_tail)
    for _ in range(10):
        blocks = [_rows(rng, r, n, spread) * rng.uniform(0.2, 5.0) for r in sizes]
        if zero_tail:
            blocks[0][:, n - zero_tail:] = 0.0
            blocks[0][:, rng.integers(0, n - zero_tail)] = 0.0   # (and one zero column inside)
        m = n - sum(sizes)
        y, x = rng.standard_normal(m), rng.standard_normal(n)
        A = rng.standard_normal((3, n))
        ix = [int(i) for i in rng.choice(n, size=5, replace=False)]
        Z, Zy, Ztx, AZ, rows = _ext.null_chain(blocks, True, y, x, A, ix)
        assert Z.shape == (n, m)
        # an orthonormal basis of the null space of the stacked rows: numpy's SVD's subspace
        np.testing.assert_allclose(Z.T @ Z, np.eye(m), atol=1e-13)
        B = np.vstack(blocks)
        np.testing.assert_allclose(B @ Z, 0.0, atol=1e-13 * np.abs(B).max() * n * spread)
        _, _, Vt = np.linalg.svd(B)
        V0 = Vt[B.shape[0]:].T
        np.testing.assert_allclose(Z @ Z.T, V0 @ V0.T, atol=1e-12 * spread)
        # the products by the reflectors equal numpy's on that basis
        np.testing.assert_allclose(Zy, Z @ y, atol=1e-13 * np.abs(y).sum())
        np.testing.assert_allclose(Ztx, Z.T @ x, atol=1e-13 * np.abs(x).sum())
        np.testing.assert_allclose(AZ, A @ Z, atol=1e-13 * np.abs(A).sum())
        np.testing.assert_allclose(rows, Z[ix], atol=1e-14 * n)
        # the same basis as the dense path's (the reflectors applied to Z's entries)
        Zd = _ext.null_chain(blocks, False, y, x, A, ix)[0]
        np.testing.assert_allclose(Z, Zd, atol=1e-13 * spread)


def test_chain_refuses_what_it_cannot_take():
    from wbc.native import _ext

    rng = np.random.default_rng(0)
    y, x, A = np.zeros(5), np.zeros(8), np.zeros((1, 8))
    with pytest.raises(ValueError):                 # a first block as tall as wide
        _ext.null_chain([rng.standard_normal((8, 8))], True, y, x, A, [])
    with pytest.raises(ValueError):                 # a block with as many rows as free directions
        _ext.null_chain([rng.standard_normal((3, 8)), rng.standard_normal((5, 8))], True, y, x,
                        A, [])
    with pytest.raises(ValueError):
        _ext.null_chain([rng.standard_normal((3, 8))], True, y, x, A, [8])


def test_whole_body_chain_equals_the_dense_basis(root):
    """tasks/humanoid.yaml from the half-sitting posture with its joints moved
    at random (0.1 and 0.3 rad, inside their limits) and random hand targets:
    the limits bind on most levels, the exact active set reads ``Z``'s rows.
    The engine with the chain (the default) against itself with ``Z``'s
    entries: the same optimum of every level, to rounding, on the ticks where
    neither ran proxsuite; the active set ran on most ticks, proxsuite as often
    in both (the degenerate active sets are the states')."""
    a, b, diffs, backend, n = humanoid_ab(root, lambda eng: eng.set_null_chain(False), 33)
    assert a._native._eng.exact_solves > 100
    assert abs(backend[0] - backend[1]) <= 3, backend
    assert len(diffs) >= 40
    assert max(diffs) < 1e-10, (np.median(diffs), max(diffs))


def test_wholebody_bench_run_with_the_chain_equals_the_dense_basis():
    """The bench's own ticks (the limits bind on most of them): 200 ticks in closed
    loop, the same configurations to rounding (proxsuite, at its 1e-9, runs on the
    ticks where the feet's point leaves the box: the loop carries what it moves)."""
    from wbc.bench import wholebody as wb

    pb = wb.problem(200)
    qs = []
    for chain in (True, False):
        stack, hand = wb.wbc_stack(pb, False, "native")
        stack._native._eng.set_null_chain(chain)
        q = pb.q0.copy()
        out = []
        for k in range(200):
            hand.set_target(pb.hand[k])
            q = pb.robot.integrate(q, stack.solve(q) * wb.DT)
            out.append(q)
        qs.append(np.array(out))
    assert np.abs(qs[0] - qs[1]).max() < 1e-8
