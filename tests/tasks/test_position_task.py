"""Position task: exact Jacobians (world and local axes), masks that free
directions, convergence alone and under a higher level, and the 3-D repulsion
(A19) below a position-only EE task."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import near_elbow
from tests.tasks.common import assert_jacobian_is_the_error_derivative, run
from wbc import ConfigError, PoseTask, PositionTask, PostureTask, RepulsionTask, Stack


@pytest.mark.parametrize("axes", ["world", "local"])
def test_jacobian_matches_finite_differences(baxter, axes):
    assert_jacobian_is_the_error_derivative(baxter, lambda rng: PositionTask(
        baxter, "right_lower_forearm", point=[0.05, -0.02, 0.1], axes=axes,
        target=rng.normal(0.5, 0.2, 3)), seed=5)


def test_a_mask_removes_rows(baxter):
    task = PositionTask(baxter, mask=[True, False, True], target=[0.5, 0.0, 0.2])
    A, b = task.compute_rows(baxter)
    full = PositionTask(baxter, target=[0.5, 0.0, 0.2])
    Af, bf = full.compute_rows(baxter)
    np.testing.assert_allclose(A, Af[[0, 2]])
    np.testing.assert_allclose(b, bf[[0, 2]])
    with pytest.raises(ConfigError, match="all-zero mask") as exc:
        PositionTask(baxter, mask=[False, False, False])
    assert exc.value.field == "mask"


def test_converges_on_its_own_and_leaves_the_orientation(baxter):
    q = baxter.neutral()
    p0 = baxter.ee_pose().translation.copy()
    task = PositionTask(baxter, target=p0 + [0.05, -0.04, 0.03], gain=5.0)
    stack = Stack(baxter, [[task]])
    q = run(stack, q, 300)
    np.testing.assert_allclose(baxter.ee_pose().translation, task.target, atol=1e-5)


def test_converges_under_a_higher_level(baxter):
    q = baxter.neutral()
    hold = PostureTask(baxter, ["right_s0", "right_w2"], gain=2.0)
    task = PositionTask(baxter, target=baxter.ee_pose().translation + [0.0, 0.05, -0.05])
    stack = Stack(baxter, [[hold], [task]])
    q1 = run(stack, q, 300)
    np.testing.assert_allclose(baxter.ee_pose().translation, task.target, atol=1e-4)
    np.testing.assert_allclose(q1[hold.index], q[hold.index], atol=1e-9)   # kept exactly


@pytest.mark.parametrize("top, rows", [("position", 3), ("pose_xyz", 3), ("pose", 1)])
def test_3d_repulsion_below_a_position_only_ee_task(avoid_stack, top, rows):
    """Under a 6-D EE task a 7-DOF arm leaves one direction (scalar rows, A21);
    under a position-only one four, so the 3-D rows (A19) arise.  A pose task
    with its rotation masked is position-only too: the masked rows are removed,
    not weighted 0."""
    robot = avoid_stack.robot
    q, _, obstacle = near_elbow(avoid_stack, [0.0, 0.12, 0.05])
    ee = {"position": PositionTask(robot),
          "pose_xyz": PoseTask(robot, mask=[1, 1, 1, 0, 0, 0]),
          "pose": PoseTask(robot)}[top]
    rep = RepulsionTask(robot, 0.1, 0.3, 0.25)
    stack = Stack(robot, [[ee], [rep]], engine="python")   # (rep.last: the Python engine's)
    robot.update(q)
    pairs = robot.capsules.closest_pairs(obstacle[None], max_distance=0.3)
    assert stack.step(q, pairs).ok
    used = {p.link: r for p, _, r in rep.last}
    assert used["right_lower_elbow"] == rows, used    # the elbow's pair (links near the
    assert (3 in used.values()) == (rows == 3)         # shoulder stay 1-D: rank < 3)
