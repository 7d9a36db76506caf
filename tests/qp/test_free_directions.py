"""A level whose rows leave a direction free, with a bound active (issue 21).

The EE pose task (6 rows) on a 7-DOF arm leaves one direction to the level
below; posed with ``A^T A + ε I`` the level's Hessian has the eigenvalue ``ε``
(1e-10) there.  ProxQP's proximal step closes ``ε / (ε + ρ)`` of the gap along
it per iteration (``ρ = 1e-6``), so a level-0 QP whose bound made the free
direction move ran out of its 200 iterations (the tick held position) on a
reachable state that the property test of tests/limits found.  The hierarchy
now adds a curvature along the free directions that the lower levels re-decide
(wbc/qp/hierarchy.py, "Free directions").  The state is kept here.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tests.conftest import ROOT

#: the state hypothesis found: joints as fractions of their half ranges, and the
#: target's offset from the EE pose (rotation vector, translation / 0.4)
U = np.array([-0.78418, 0.0, 0.0, 0.14036, 1e-6, -0.78418, 0.73899])
PUSH_ROT = np.array([0.25940, 1e-10, 1e-12])
PUSH_POS = np.array([1e-12, -0.78572, 0.0])


def level0_state(stack):
    """``q`` of the failing state, with the stack's pose target set."""
    robot = stack.robot
    lo, hi = robot.limits.q_min, robot.limits.q_max
    q = 0.5 * (lo + hi) + 0.5 * (hi - lo) * U
    robot.update(q)
    stack.pose.set_target(robot.ee_pose() * pin.SE3(pin.exp3(PUSH_ROT), 0.4 * PUSH_POS))
    return q


def daqp_level0(stack, q):
    """The level-0 QP solved by an active-set solver (daqp, exact): the reference."""
    import qpsolvers

    robot = stack.robot
    robot.update(q)
    A, b = stack.pose.compute_rows(robot)
    eps = stack.solver.regularization
    lo, hi = robot.limits.q_min, robot.limits.q_max
    v = robot.limits.v_max
    lb = np.maximum((lo - q) / stack.dt, -v)
    ub = np.minimum((hi - q) / stack.dt, v)
    x = qpsolvers.solve_qp(A.T @ A + eps * np.eye(robot.nv), -A.T @ b, lb=lb, ub=ub,
                           solver="daqp")
    return x, lb, ub


@pytest.fixture()
def stack():
    from wbc.stack import load_stack

    return load_stack(ROOT / "tasks" / "avoid.yaml")


def test_the_level_whose_bound_moves_the_free_direction_is_solved(stack):
    q = level0_state(stack)
    ref, lb, ub = daqp_level0(stack, q)
    assert np.sum((ref <= lb + 1e-9) | (ref >= ub - 1e-9)) >= 2     # bounds do bind
    for _ in range(3):                              # cold, then warm-started
        cmd = stack.step(q, [])
        assert cmd.ok, cmd.message
        # level 0 is the whole answer here (no obstacle: level 1 is the posture at
        # weight beta = 1, solved in the one free direction left): its task value
        stack.robot.update(q)
        A, _ = stack.pose.compute_rows(stack.robot)
        np.testing.assert_allclose(A @ cmd.q_dot, A @ ref, atol=1e-6)
        assert np.all(cmd.q_dot >= lb - 1e-9) and np.all(cmd.q_dot <= ub + 1e-9)


def test_the_free_direction_s_curvature_is_what_makes_proxsuite_converge(stack):
    """The mechanism: the level-0 QP as posed before (``A^T A + ε I``) does not
    converge in proxsuite's 200 iterations; with ``μ N N^T`` along the free
    direction (the hierarchy's ``free_curvature``) it does, to the exact task value."""
    from wbc.errors import NoSolutionFound
    from wbc.qp.backends import ProxsuiteBackend
    from wbc.qp.hierarchy import Constraints, null_space

    q = level0_state(stack)
    ref, lb, ub = daqp_level0(stack, q)
    robot = stack.robot
    robot.update(q)
    A, b = stack.pose.compute_rows(robot)
    eps = stack.solver.regularization
    H, g = A.T @ A + eps * np.eye(robot.nv), -A.T @ b
    E, e = np.zeros((0, robot.nv)), np.zeros(0)
    with pytest.raises(NoSolutionFound, match="MAX_ITER"):
        ProxsuiteBackend(robot.nv).solve(0, H, g, E, e, Constraints(lb, ub))
    N = null_space(A, 1e-9)
    assert N.shape == (robot.nv, 1)
    mu = stack.solver.free_curvature * np.max(np.diag(H))
    x = ProxsuiteBackend(robot.nv).solve(0, H + mu * N @ N.T, g, E, e, Constraints(lb, ub))
    np.testing.assert_allclose(A @ x, A @ ref, atol=1e-6)


def _self_motion_case(stack, rng):
    """The pose rows ``A x = b`` at random joints, and a box ``p ± a dt`` (an
    acceleration limit's, ``a dt`` = 0.08 rad/s) centred on a command ``p`` that
    meets them while moving 1.2 rad/s (at its largest joint) along the free
    direction: the avoidance's running self-motion.  Joints where the rows'
    singular values are all >= 0.1 (twice the near-singular damping's σ_0,
    which trades the task near a singularity by design)."""
    from wbc.qp.hierarchy import null_space

    robot = stack.robot
    lo, hi = robot.limits.q_min, robot.limits.q_max
    while True:
        q = lo + (hi - lo) * rng.uniform(0.2, 0.8, robot.nv)
        robot.update(q)
        stack.pose.set_target(robot.ee_pose() * pin.SE3(pin.exp3(rng.normal(0, 0.05, 3)),
                                                        rng.normal(0, 0.01, 3)))
        A, b = stack.pose.compute_rows(robot)
        if np.linalg.svd(A, compute_uv=False)[-1] >= 0.1:
            break
    N = null_space(A, 1e-9)
    n = N[:, 0] / np.max(np.abs(N[:, 0]))
    p = np.linalg.pinv(A) @ b + 1.2 * rng.choice([-1.0, 1.0]) * n
    return A, b, p - 0.08, p + 0.08


def test_a_box_centred_on_a_running_self_motion_leaves_the_first_level_exact(stack):
    """The first level's curvature is centred on the box (wbc/qp/hierarchy.py,
    "Free directions").  Centred on 0 it pulled the free direction away from a
    box around a fast self-motion; the box's faces couple the free direction with
    the task's, and the pose level gave up ~0.1 m/s of its task (the obstacle
    carry from below).  Here the level's rows are met exactly, with a second
    level below it and alone; alone, the answer is the least motion among the
    level's optima, against daqp's ``min |x|^2`` s.t. ``A x = b`` and the box."""
    import qpsolvers

    from wbc.qp.hierarchy import Constraints, HierarchicalSolver, Level

    rng = np.random.default_rng(7)
    nv = stack.robot.nv
    for _ in range(20):
        A, b, lb, ub = _self_motion_case(stack, rng)
        box = Constraints(lb, ub)
        assert not np.all((np.linalg.pinv(A) @ b >= lb) & (np.linalg.pinv(A) @ b <= ub))
        below = Level(np.eye(nv)[:1], np.array([rng.normal()]))
        for levels in ([Level(A, b), below], [Level(A, b)]):
            x = HierarchicalSolver(nv).solve(levels, box)
            np.testing.assert_allclose(A @ x, b, atol=1e-8)
            assert np.all(x >= lb - 1e-12) and np.all(x <= ub + 1e-12)
        ref = qpsolvers.solve_qp(np.eye(nv), np.zeros(nv), A=A, b=b, lb=lb, ub=ub,
                                 solver="daqp")
        np.testing.assert_allclose(x, ref, atol=1e-7)
