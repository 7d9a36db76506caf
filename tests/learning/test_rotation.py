"""The smallest rotation between two directions (used by the similarity scaling)."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.learning.rotation import rotation_between


def test_rotation_between() -> None:
    rng = np.random.default_rng(3)
    for n in (2, 3, 5):
        a, b = rng.normal(size=n), rng.normal(size=n)
        r = rotation_between(a, b)
        np.testing.assert_allclose(r @ r.T, np.eye(n), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
        np.testing.assert_allclose(r @ (a / np.linalg.norm(a)), b / np.linalg.norm(b), atol=1e-12)
        r2 = rotation_between(a, -a)
        np.testing.assert_allclose(r2 @ a, -a, atol=1e-12)
        assert np.linalg.det(r2) == pytest.approx(1.0)
