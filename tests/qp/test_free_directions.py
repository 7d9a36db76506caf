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
