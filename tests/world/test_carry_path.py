"""The partner's planned path (wbc/world/carry_path.py): by arc length, bowed sideways."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.world.carry_path import CarryPath, bow_vector


def test_the_path_runs_through_its_waypoints_by_arc_length():
    p = CarryPath(np.array([0.3, 0.4, 0.0]), [np.array([0.3, 0.0, 0.0])])   # 0.3 then 0.4 m
    assert p.length == pytest.approx(0.7)
    np.testing.assert_allclose(p.at(0.0), [0.0, 0.0, 0.0])
    np.testing.assert_allclose(p.at(0.3 / 0.7), [0.3, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(p.at(0.5), [0.3, 0.05, 0.0], atol=1e-12)
    np.testing.assert_allclose(p.at(1.0), [0.3, 0.4, 0.0])
    np.testing.assert_allclose(p.at(2.0), [0.3, 0.4, 0.0])            # held past the end
    _, tangent = p.at_with_tangent(0.2)                              # d point / d phase
    np.testing.assert_allclose(tangent, [0.7, 0.0, 0.0], atol=1e-12)
    eps = 1e-6
    fd = (p.at(0.8 + eps) - p.at(0.8 - eps)) / (2 * eps)
    np.testing.assert_allclose(p.at_with_tangent(0.8)[1], fd, atol=1e-6)


def test_the_bow_is_horizontal_across_the_path_and_towards_u_for_a_positive_side():
    u = np.array([0.0, 1.0, 0.0])
    path = CarryPath(np.array([0.3, 0.0, 0.2]), [])
    b = bow_vector(u, path, 0.04, 1.0)
    assert np.linalg.norm(b) == pytest.approx(0.04 * path.length)
    assert b[2] == 0.0 and b @ np.array([0.3, 0.0, 0.0]) == pytest.approx(0.0)
    assert b @ u > 0
    np.testing.assert_allclose(bow_vector(u, path, 0.04, -1.0), -b)
    # a vertical path bows along u; no curvature, no bow
    up = CarryPath(np.array([0.0, 0.0, 0.2]), [])
    np.testing.assert_allclose(bow_vector(u, up, 0.05, 1.0), 0.05 * 0.2 * u)
    assert not np.any(bow_vector(u, path, 0.0, 1.0))
