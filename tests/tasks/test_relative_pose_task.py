"""Relative pose (one frame in another: two hands on one box) on both Baxter arms."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tests.conftest import fd_jacobian
from tests.tasks.common import load, run
from wbc import ConfigError, PoseTask, RelativePoseTask, Stack


@pytest.fixture(scope="module")
def arms():
    return load("baxter_both_arms.yaml")


def _box_grip(robot):
    """The left hand's target in the right hand: both hands pointing down the same
    way, 0.45 m apart instead of 1.1 (a box between them)."""
    robot.update(robot.neutral())
    T = robot.frame_pose(robot.frame_id("right_hand")).actInv(
        robot.frame_pose(robot.frame_id("left_hand")))
    return pin.SE3(np.eye(3), 0.4 * T.translation)


def test_jacobian_matches_finite_differences(arms):
    rng = np.random.default_rng(4)
    for _ in range(3):
        q = arms.random_configuration(rng)
        arms.update(q)
        task = RelativePoseTask(arms, "left_hand", "right_hand",
                                target=pin.SE3(pin.exp3(rng.normal(0, 0.4, 3)),
                                               rng.normal(0, 0.2, 3)))
        J = task.compute_jacobian(arms)
        J_fd = -fd_jacobian(arms, q, lambda t=task: t.compute_error(arms))
        np.testing.assert_allclose(J, J_fd, atol=5e-6)


def test_converges_on_its_own_with_both_hands_moving(arms):
    q = arms.neutral()
    arms.update(q)
    task = RelativePoseTask(arms, "left_hand", "right_hand", target=_box_grip(arms))
    q = run(Stack(arms, [[task]]), q, 300)
    np.testing.assert_allclose(task.compute_error(arms), 0.0, atol=1e-5)
    np.testing.assert_allclose(task.relative_pose(arms).homogeneous, _box_grip(arms).homogeneous,
                               atol=1e-5)


def test_converges_under_a_higher_level(arms):
    """The right hand held where it is (level 0); the left hand comes to the box."""
    q = arms.neutral()
    arms.update(q)
    right = PoseTask(arms, "right_hand")
    right.set_target(arms.frame_pose(arms.frame_id("right_hand")))
    task = RelativePoseTask(arms, "left_hand", "right_hand", target=_box_grip(arms))
    q = run(Stack(arms, [[right], [task]]), q, 300)
    np.testing.assert_allclose(task.compute_error(arms), 0.0, atol=1e-5)
    np.testing.assert_allclose(right.compute_error(arms), 0.0, atol=1e-9)


def test_a_frame_relative_to_itself_and_masks(arms):
    with pytest.raises(ConfigError) as exc:
        RelativePoseTask(arms, "left_hand", "left_gripper")   # the alias of the same frame
    assert exc.value.field == "root" and exc.value.value == "left_gripper"
    task = RelativePoseTask(arms, "left_hand", "right_hand", mask=[1, 1, 1, 0, 0, 1])
    assert task.compute_rows(arms)[0].shape == (4, 14)
