"""The phase (A3) and the forcing term's basis (A4-A5)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbc.learning.basis import GaussianBasis
from wbc.learning.canonical import ALPHA_PHASE, CanonicalSystem


def test_phase_solves_a3_and_is_001_at_the_nominal_end() -> None:
    cs = CanonicalSystem(tau=2.5)
    t = np.linspace(0.0, 5.0, 2001)
    s = cs.phase(t)
    assert s[0] == 1.0
    # tau ds/dt = -alpha s, checked against a finite difference (independent of the formula)
    ds = np.gradient(s, t, edge_order=2)
    np.testing.assert_allclose(cs.tau * ds, -cs.alpha * s, rtol=1e-4, atol=1e-7)
    assert cs.phase(2.5) == pytest.approx(0.01)
    assert ALPHA_PHASE == pytest.approx(math.log(100.0))
    np.testing.assert_allclose(cs.time(cs.phase(t[1:])), t[1:], rtol=1e-12)
    np.testing.assert_allclose(cs.progress(t), t / 2.5)


def test_canonical_rejects_bad_parameters() -> None:
    with pytest.raises(ValueError, match="tau"):
        CanonicalSystem(tau=0.0)
    with pytest.raises(ValueError, match="alpha"):
        CanonicalSystem(tau=1.0, alpha=-1.0)
    with pytest.raises(ValueError, match="phase"):
        CanonicalSystem().time([0.0])


def test_basis_centres_are_evenly_spaced_in_time() -> None:
    b = GaussianBasis(40)
    u_of_c = -np.log(b.centers) / b.alpha_phase
    np.testing.assert_allclose(np.diff(u_of_c), 1.0 / 39.0, rtol=1e-12)
    assert b.centers[0] == 1.0 and b.centers[-1] == pytest.approx(0.01)
    # neighbours cross at the overlap value 0.5
    i = 10
    mid = 0.5 * (b.centers[i] + b.centers[i + 1])
    phi = b.activations(mid)[0]
    assert phi[i] == pytest.approx(0.5, rel=1e-9)


def test_normalised_basis_sums_to_one_and_its_derivative_is_right() -> None:
    b = GaussianBasis(40)
    s = np.concatenate([np.linspace(1e-9, 1.2, 3001), [1e-30, 0.0]])
    psi, dpsi = b.normalized_with_derivative(s)
    assert np.all(np.isfinite(psi)) and np.all(np.isfinite(dpsi))
    np.testing.assert_allclose(psi.sum(axis=1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(b.normalized(s), psi)
    h = 1e-7
    x = np.linspace(0.02, 0.98, 50)
    num = (b.normalized(x + h) - b.normalized(x - h)) / (2 * h)
    np.testing.assert_allclose(b.normalized_with_derivative(x)[1], num,
                               atol=1e-4 * np.abs(num).max())


def test_basis_rejects_bad_parameters() -> None:
    with pytest.raises(ValueError):
        GaussianBasis(1)
    with pytest.raises(ValueError):
        GaussianBasis(10, overlap=1.0)
