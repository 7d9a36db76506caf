"""Orientation task: exact SO(3)-log Jacobians (local and world axes), the
feed-forward of a turning target, convergence alone and under a higher level."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tests.tasks.common import assert_jacobian_is_the_error_derivative, run
from wbc import OrientationTask, PositionTask, Stack


def _target(robot, rot=(0.3, -0.2, 0.4)):
    return pin.exp3(np.asarray(rot)) @ robot.ee_pose().rotation


@pytest.mark.parametrize("axes", ["local", "world"])
def test_jacobian_matches_finite_differences(baxter, axes):
    assert_jacobian_is_the_error_derivative(baxter, lambda rng: OrientationTask(
        baxter, "right_wrist", target=_target(baxter, rng.normal(0, 0.5, 3)), axes=axes), seed=8)


@pytest.mark.parametrize("axes", ["local", "world"])
def test_feed_forward_cancels_a_turning_target(baxter, axes):
    q = baxter.neutral()
    task = OrientationTask(baxter, target=_target(baxter), gain=0.0, axes=axes)
    w = np.array([0.3, -0.2, 0.5])
    task.set_target(task.target, w)
    A, b = task.compute_rows(baxter)
    e0 = task.compute_error(baxter)
    qd = np.linalg.lstsq(A, b, rcond=None)[0]
    dt = 1e-6
    task.set_target(pin.exp3(w * dt) @ task.target, w)
    baxter.update(q + qd * dt)
    np.testing.assert_allclose(task.compute_error(baxter), e0, atol=1e-9)


def test_converges_on_its_own(baxter):
    task = OrientationTask(baxter, target=_target(baxter), gain=4.0)
    run(Stack(baxter, [[task]]), baxter.neutral(), 400)
    np.testing.assert_allclose(baxter.ee_pose().rotation, task.target, atol=1e-6)


def test_converges_under_a_position_task(baxter):
    p0 = baxter.ee_pose().translation.copy()
    top = PositionTask(baxter, target=p0)
    task = OrientationTask(baxter, target=_target(baxter), gain=4.0, mask=[True, True, False])
    assert task.compute_rows(baxter)[0].shape == (2, 7)
    run(Stack(baxter, [[top], [task]]), baxter.neutral(), 400)
    np.testing.assert_allclose(task.compute_error(baxter), 0.0, atol=1e-6)
    np.testing.assert_allclose(baxter.ee_pose().translation, p0, atol=1e-9)
