"""The native tick equals the Python ``Stack.step`` on ``tasks/basic.yaml``
(EE pose + light posture in one level: proxsuite every tick, with its box).

Tick by tick from the same solver state (both cold: proxsuite's iterations
then start from the same point and differ by rounding only) they agree to
1e-9.  Warm-started sequences, each engine with its own history, agree to
proxsuite's own tolerance: ``eps_abs`` (1e-9) over the smallest Hessian
eigenvalue (the posture weight, 1e-3), i.e. 1e-6.
"""

from __future__ import annotations

import numpy as np
import pytest

from wbc.native.testing import random_case, tick_both, twins

TOL = 1e-9
WARM_TOL = 1e-6


@pytest.fixture(scope="module")
def stacks(request):
    root = request.config.rootpath
    return twins(root / "tasks" / "basic.yaml")


@pytest.mark.parametrize("outside,label", [(-0.1, "limits inactive"), (0.02, "limits active")])
def test_random_ticks_equal(stacks, outside, label):
    a, b = stacks
    rng = np.random.default_rng(1 if outside < 0 else 2)
    worst = 0.0
    active = 0
    for _ in range(300):
        case = random_case(rng, a, outside=outside, target_step=0.005 if outside < 0 else 0.2)
        ca, cb = tick_both(a, b, case, [], cold=True)
        assert ca.ok and cb.ok
        worst = max(worst, float(np.max(np.abs(ca.q_dot - cb.q_dot))))
        np.testing.assert_allclose(cb.q_target, ca.q_target, atol=TOL * a.dt, rtol=0)
        assert ca.warnings == cb.warnings
        lb = np.maximum((a.robot.limits.q_min - case.q) / a.dt, -a.robot.limits.v_max)
        ub = np.minimum((a.robot.limits.q_max - case.q) / a.dt, a.robot.limits.v_max)
        active += bool(np.any(np.isclose(ca.q_dot, lb, atol=1e-9) |
                              np.isclose(ca.q_dot, ub, atol=1e-9)))
    assert worst < TOL, worst
    if outside > 0:   # both regimes are covered
        assert active > 100, f"only {active} ticks with an active limit"
    else:
        assert active < 60, f"{active} ticks with an active limit"


def test_closed_loop_rollout_equal(stacks):
    """A rollout integrating each engine's own command stays together."""
    a, b = stacks
    rng = np.random.default_rng(3)
    case = random_case(rng, a, outside=-0.2, moving=False)
    qa = qb = case.q.copy()
    for s in (a, b):
        s.pose.set_target(case.target)
    for _ in range(200):
        ca, cb = a.step(qa), b.step(qb)
        qa, qb = ca.q_target, cb.q_target
    assert np.max(np.abs(qa - qb)) < WARM_TOL * a.dt * 10


def test_q_ref_equal(stacks):
    a, b = stacks
    rng = np.random.default_rng(4)
    for _ in range(50):
        case = random_case(rng, a, outside=0.0)
        q_ref = case.q + rng.normal(0.0, 0.01, case.q.shape)
        ca, cb = tick_both(a, b, case, [], q_ref=q_ref, cold=True)
        assert ca.ok and cb.ok
        assert np.max(np.abs(ca.q_dot - cb.q_dot)) < TOL
        np.testing.assert_allclose(cb.q_target, ca.q_target, atol=TOL * a.dt, rtol=0)


def test_warm_started_sequence_within_solver_tolerance(stacks):
    a, b = stacks
    rng = np.random.default_rng(5)
    for _ in range(300):
        case = random_case(rng, a, outside=0.02, target_step=0.2)
        ca, cb = tick_both(a, b, case, [])
        assert ca.ok and cb.ok
        assert np.max(np.abs(ca.q_dot - cb.q_dot)) < WARM_TOL
