"""The fully native tick from obstacle points (``NativeEngine.solve_points``):
its closest pairs are ``CapsuleModel.closest_pairs``'s and its command is that
of ``solve`` with them."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.native.testing import random_case, twins


@pytest.fixture(scope="module")
def stacks(request):
    return twins(request.config.rootpath / "tasks" / "avoid.yaml")


@pytest.mark.parametrize("per", ["link", "capsule"])
@pytest.mark.parametrize("n_points,max_pairs", [(1, None), (8, None), (300, 3), (50, 8)])
def test_solve_points_equals_closest_pairs_then_solve(stacks, per, n_points, max_pairs):
    a, b = stacks
    nat = b._native
    rng = np.random.default_rng(n_points)
    for _ in range(30):
        case = random_case(rng, a, outside=-0.1, n_points=n_points, spread=0.2)
        a.robot.update(case.q)
        pairs = a.robot.capsules.closest_pairs(case.points, per=per, max_distance=0.3)
        pairs = pairs[:max_pairs] if max_pairs else pairs
        b.pose.set_target(case.target, case.velocity)
        nat.reset()
        x_pairs = b.solve(case.q, pairs)
        beta_pairs = nat.beta
        nat.reset()
        x_pts = nat.solve_points(case.q, case.points, per=per, max_distance=0.3,
                                 max_pairs=max_pairs)
        assert nat.beta == pytest.approx(beta_pairs, abs=1e-12)
        assert np.max(np.abs(x_pts - x_pairs)) < 1e-9


def test_no_points(stacks):
    a, b = stacks
    q = a.robot.q_ref.copy()
    x = b._native.solve_points(q, np.zeros((0, 3)))
    assert b._native.beta == 1.0 and np.all(np.isfinite(x))


def test_bad_per(stacks):
    with pytest.raises(ValueError, match="per"):
        stacks[1]._native.solve_points(np.zeros(7), np.zeros((1, 3)), per="joint")
