"""The native tick equals the Python ``Stack.step`` on the paper's stack
(``tasks/avoid.yaml``: EE pose above; repulsion ``1 - β`` and posture ``β``).

On a 7-DOF arm under the 6-D pose task every repulsion pair takes the scalar
fallback (A21) and level 2 is the exact 1-D interval; with no limit active
level 1 is the SVD closed form, so nothing iterates and the two agree to
1e-9 whatever their history.  Where a limit binds, level 1 goes to proxsuite,
whose answer along the pose task's null direction (curvature ε = 1e-10 only)
depends on its warm start: differently warmed, the two engines can differ
there by ~0.1 rad/s (so could two Python stacks with different histories),
so every tick here starts both cold, from the same solver state.  Even so, that
Hessian ``J^T J + 1e-10 I`` amplifies rounding on a handful of ticks beyond
1e-9 (up to ~1e-8 seen): the tests allow 2 % of the QP ticks up to 1e-6.
"""

from __future__ import annotations

import numpy as np
import pytest

from wbc.native.testing import pairs_at, pairs_for, qp_ran, random_case, tick_both, twins

TOL = 1e-9


@pytest.fixture(scope="module")
def stacks(request):
    return twins(request.config.rootpath / "tasks" / "avoid.yaml")


@pytest.mark.parametrize("regime", ["beta 0", "beta between", "beta 1", "mixed"])
@pytest.mark.parametrize("n_pairs", [1, 3, 6])
def test_limits_inactive(stacks, regime, n_pairs):
    a, b = stacks
    rng = np.random.default_rng([n_pairs, len(regime), ord(regime[-1])])
    lo, hi = {"beta 0": (0.02, 0.09), "beta between": (0.11, 0.29),
              "beta 1": (0.31, 0.6), "mixed": (0.02, 0.5)}[regime]
    betas, qp_ticks, worst = [], 0, 0.0
    for _ in range(60):
        case = random_case(rng, a, outside=-0.15, target_step=0.005)
        pairs = pairs_at(a, case.q, rng.uniform(lo, hi, n_pairs), rng)
        ca, cb = tick_both(a, b, case, pairs, cold=True)
        assert ca.ok and cb.ok
        assert ca.beta == cb.beta
        betas.append(ca.beta)
        d = float(np.max(np.abs(ca.q_dot - cb.q_dot)))
        if qp_ran(a):   # a limit was active after all: see test_limits_active_cold
            qp_ticks += 1
            assert d < 1e-6
        else:
            worst = max(worst, d)
        assert a.repulsion.last == [] or all(rows == 1 for _, _, rows in a.repulsion.last)
    assert worst < TOL, worst
    betas = np.array(betas)
    if regime == "beta 0":
        assert np.all(betas == 0.0)
    elif regime == "beta 1":
        assert np.all(betas == 1.0)
    elif regime == "beta between":
        assert np.all((betas > 0) & (betas < 1))
    assert qp_ticks < 20   # most ticks are the closed forms


def test_rank_zero_pairs(stacks):
    """Pairs on EE-rigid links (rank 0 in the null space): the same command up
    to the ε-amplified rounding noise described at wbc.native.testing.EE_RIGID,
    never NaN."""
    a, b = stacks
    rng = np.random.default_rng(6)
    for _ in range(60):
        case = random_case(rng, a, outside=-0.15, target_step=0.005)
        pairs = pairs_at(a, case.q, rng.uniform(0.02, 0.4, 2), rng, rigid=True)
        ca, cb = tick_both(a, b, case, pairs, cold=True)
        assert ca.ok and cb.ok and ca.beta == cb.beta
        assert all(rank == 0 for _, rank, _ in a.repulsion.last)
        assert np.all(np.isfinite(cb.q_dot))
        assert np.max(np.abs(ca.q_dot - cb.q_dot)) < 1e-5


def test_no_pairs(stacks):
    a, b = stacks
    rng = np.random.default_rng(7)
    for _ in range(50):
        case = random_case(rng, a, outside=-0.1, target_step=0.01)
        ca, cb = tick_both(a, b, case, [], cold=True)
        assert ca.beta == cb.beta == 1.0
        assert np.max(np.abs(ca.q_dot - cb.q_dot)) < TOL


def test_limits_active_cold(stacks):
    a, b = stacks
    rng = np.random.default_rng(8)
    diffs, qp = [], 0
    for _ in range(400):
        case = random_case(rng, a, outside=0.01, target_step=0.05, n_points=4)
        pairs = pairs_for(a, case, max_distance=0.3)
        ca, cb = tick_both(a, b, case, pairs, cold=True)
        assert ca.ok == cb.ok and ca.beta == cb.beta and ca.warnings == cb.warnings
        d = float(np.max(np.abs(ca.q_dot - cb.q_dot)))
        if qp_ran(a):
            qp += 1
            diffs.append(d)
        else:
            assert d < TOL
    diffs = np.array(diffs)
    assert qp > 100, qp
    assert np.max(diffs) < 1e-6
    assert np.mean(diffs > TOL) < 0.02, np.sort(diffs)[-10:]


def test_posture_reference_and_offset_followed(stacks):
    """Posture references (set or edited in place), EE offsets and dt reach the
    native engine the same way they reach the Python one."""
    a, b = stacks
    rng = np.random.default_rng(9)
    case = random_case(rng, a, outside=-0.2, target_step=0.005)
    pairs = pairs_at(a, case.q, [0.2], rng)

    def check():
        ca, cb = tick_both(a, b, case, pairs, cold=True)
        assert np.max(np.abs(ca.q_dot - cb.q_dot)) < TOL

    check()
    ref = a.robot.q_ref + 0.1
    for s in (a, b):
        s.set_posture_reference(ref)
    check()
    for s in (a, b):
        posture = s.levels[1][1].task
        posture.reference[0] += 0.05    # edited in place
    check()
    for s in (a, b):
        s.pose.set_offset(np.array([0.003, -0.002, 0.001]))
    check()
    for s in (a, b):
        s.set_dt(0.004)
    check()
    for s in (a, b):
        s.set_dt(0.01)
        s.pose.set_offset(np.zeros(3))
        s.set_posture_reference(s.robot.q_ref)


def test_first_tick_without_target_holds_the_pose(root):
    a, b = twins(root / "tasks" / "avoid.yaml")
    q = a.robot.q_ref.copy()
    ca, cb = a.step(q), b.step(q)
    assert np.max(np.abs(ca.q_dot - cb.q_dot)) < TOL
    assert np.allclose(b.pose.target.homogeneous, a.pose.target.homogeneous, atol=1e-12)
