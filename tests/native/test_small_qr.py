"""The native tick's wide factorisation (``src/common.hpp``: ``SmallQR``): the
null-space basis of a wide block of rows, by the compact WY form (the whole
body's feet, 12 x 38) and by the reflectors one by one (the EE pose, 6 x 7),
against numpy's SVD (an independent reference: the same subspace)."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.native import available

pytestmark = pytest.mark.skipif(not available(), reason="native extension not built")


@pytest.mark.parametrize("m, n", [(6, 7), (12, 38), (4, 12), (20, 38), (3, 30), (1, 9)])
@pytest.mark.parametrize("wy", [True, False])
def test_null_basis_is_an_orthonormal_basis_of_the_null_space(m: int, n: int, wy: bool):
    from wbc.native import _ext

    rng = np.random.default_rng(m * 100 + n)
    for _ in range(5):
        A = rng.standard_normal((m, n)) * rng.uniform(0.1, 10.0, size=(m, 1))
        N = _ext.qr_null_basis(A, wy)
        assert N.shape == (n, n - m)
        np.testing.assert_allclose(N.T @ N, np.eye(n - m), atol=1e-13)
        np.testing.assert_allclose(A @ N, 0.0, atol=1e-13 * np.abs(A).max() * n)
        # the same subspace as the SVD's null space: equal projectors
        _, _, Vt = np.linalg.svd(A)
        V0 = Vt[m:].T
        np.testing.assert_allclose(N @ N.T, V0 @ V0.T, atol=1e-12)


def test_wy_and_reflector_sweep_give_the_same_basis():
    from wbc.native import _ext

    rng = np.random.default_rng(7)
    A = rng.standard_normal((12, 38))
    # not only the subspace: the same basis vectors (Q's last columns), to rounding
    np.testing.assert_allclose(_ext.qr_null_basis(A, True), _ext.qr_null_basis(A, False),
                               atol=1e-13)


@pytest.mark.parametrize("wy", [True, False])
def test_null_basis_with_zero_trailing_columns(wy: bool):
    """A block whose last columns are zero (the whole body's feet: the torso, arms
    and head, 20 of 38): the reflectors stop where its rows do; the basis is
    still orthonormal, spans the null space, and holds the zero columns' unit
    vectors."""
    from wbc.native import _ext

    rng = np.random.default_rng(12)
    for m, n, z in [(12, 38, 20), (6, 7, 1), (3, 30, 26), (4, 12, 8)]:
        A = rng.standard_normal((m, n))
        A[:, n - z:] = 0.0
        N = _ext.qr_null_basis(A, wy)
        np.testing.assert_allclose(N.T @ N, np.eye(n - m), atol=1e-13)
        np.testing.assert_allclose(A @ N, 0.0, atol=1e-13 * np.abs(A).max() * n)
        _, _, Vt = np.linalg.svd(A)
        V0 = Vt[m:].T
        np.testing.assert_allclose(N @ N.T, V0 @ V0.T, atol=1e-12)
        P = N @ N.T                                 # e_i (i >= n - z) lies in the null space
        np.testing.assert_allclose(P[n - z:, n - z:], np.eye(z), atol=1e-13)
