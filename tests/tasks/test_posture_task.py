"""Posture task (A22-A23): Jacobian, rows, and recovery once the obstacle is gone."""

from __future__ import annotations

import numpy as np

from tests.conftest import fd_jacobian, near_elbow, random_q
from wbc.tasks import PostureTask


def test_jacobian_matches_finite_differences(baxter):
    task = PostureTask(baxter)
    q = random_q(baxter, np.random.default_rng(0))
    baxter.update(q)
    J = task.compute_jacobian(baxter)
    J_fd = -fd_jacobian(baxter, q, lambda: task.compute_error(baxter), eps=1e-6)
    np.testing.assert_allclose(J, J_fd, atol=1e-8)
    assert task.joints == ["right_s1", "right_e1", "right_w1"]


def test_rows_are_the_gain_times_the_error(baxter):
    task = PostureTask(baxter, gain=[1.0, 2.0, 3.0])
    q = baxter.neutral() + 0.1
    baxter.update(q)
    _, b = task.compute_rows(baxter)
    np.testing.assert_allclose(b, [-0.1, -0.2, -0.3])


def test_recovery_joints_return_once_the_obstacle_is_gone(avoid_stack):
    """S1/E1/W1 leave their reference while an obstacle is near the elbow and come
    back after it leaves, with the EE on its target throughout (Fig. A1)."""
    stack = avoid_stack
    robot = stack.robot
    q, ee0, obstacle = near_elbow(stack, [0.0, 0.12, 0.05])
    idx = robot.recovery_indices
    dev, ee_err = [], []
    for k in range(900):
        robot.update(q)
        pts = obstacle[None] if k < 300 else np.zeros((0, 3))
        pairs = robot.capsules.closest_pairs(pts, max_distance=stack.repulsion.L_max)
        cmd = stack.step(q, pairs)
        assert cmd.ok, cmd.message
        q = cmd.q_target
        dev.append(np.abs(q[idx] - robot.q_ref[idx]).max())
        robot.update(q)
        ee_err.append(np.linalg.norm(robot.ee_pose().translation - ee0))
    assert max(dev[:300]) > 0.05          # the obstacle moved the posture
    assert dev[-1] < 1e-3                 # and it came back
    assert max(ee_err) < 2e-3             # the hand kept its place
