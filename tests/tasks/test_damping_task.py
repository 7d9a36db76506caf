"""Damping task: ``S q' = 0``; alone it holds the robot still, under a higher
level it gives that level's minimum-norm solution."""

from __future__ import annotations

import numpy as np

from tests.conftest import random_q
from tests.tasks.common import run
from wbc import DampingTask, PositionTask, Stack


def test_rows_and_jacobian(baxter):
    task = DampingTask(baxter, ["right_e0", "right_w2"])
    A, b = task.compute_rows(baxter)
    np.testing.assert_array_equal(A, np.eye(7)[[2, 6]])
    np.testing.assert_array_equal(b, 0.0)
    assert DampingTask(baxter).compute_jacobian(baxter).shape == (7, 7)


def test_alone_it_holds_still(baxter):
    q = random_q(baxter, np.random.default_rng(3))
    q1 = run(Stack(baxter, [[DampingTask(baxter)]]), q, 5)
    np.testing.assert_allclose(q1, q, atol=1e-12)


def test_under_a_higher_level_it_gives_the_minimum_norm_command(baxter):
    """Damping settles the 4 directions a position task leaves free at rest: the
    command is the position rows' pseudo-inverse solution, ``J^+ b``.  (Seed 3:
    seed 4's position Jacobian has a singular value of 0.033 m/rad, inside the
    near-singular damping's region σ < σ_0, where the answer is the damped
    least squares: tests/qp/test_damping.py.)"""
    q = random_q(baxter, np.random.default_rng(3))
    baxter.update(q)
    top = PositionTask(baxter, target=baxter.ee_pose().translation + [0.02, -0.01, 0.03])
    stack = Stack(baxter, [[top], [DampingTask(baxter)]])
    stack.solver.min_norm = "never"      # damping alone settles the rest
    qd = stack.solve(q)
    A, b = top.compute_rows(baxter)
    np.testing.assert_allclose(qd, np.linalg.pinv(A) @ b, atol=1e-8)
    # and the position converges (from the reference posture: far from singular)
    q = baxter.neutral()
    baxter.update(q)
    top.set_target(baxter.ee_pose().translation + [0.02, -0.01, 0.03])
    run(stack, q, 300)
    np.testing.assert_allclose(baxter.ee_pose().translation, top.target, atol=1e-5)
