"""β of (A29), sign slip corrected; ``1 - β = h(L)`` of (A19)."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.tasks.blend import beta
from wbc.tasks.repulsion import repulsion_speed


def test_beta_thresholds_and_continuity():
    L_min, L_max = 0.1, 0.3
    assert beta(0.05, L_min, L_max) == 0.0
    assert beta(L_min, L_min, L_max) == 0.0
    assert beta(0.2, L_min, L_max) == pytest.approx(0.5)
    assert beta(L_max, L_min, L_max) == 1.0
    assert beta(2.0, L_min, L_max) == 1.0
    assert beta(np.inf, L_min, L_max) == 1.0
    L = np.linspace(0.0, 0.5, 2001)
    b = np.array([beta(x, L_min, L_max) for x in L])
    assert np.all(np.diff(b) >= 0) and np.max(np.abs(np.diff(b))) < 2e-3


def test_one_minus_beta_is_the_speed_profile():
    L = np.linspace(0.0, 0.5, 101)
    b = np.array([beta(x, 0.1, 0.3) for x in L])
    np.testing.assert_allclose(1.0 - b, repulsion_speed(L, 0.1, 0.3, 1.0), atol=1e-12)


def test_bad_thresholds_raise():
    with pytest.raises(ValueError, match="L_max > L_min"):
        beta(0.2, 0.3, 0.1)
