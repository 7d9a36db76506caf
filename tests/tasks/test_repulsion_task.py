"""Repulsion task (A19-A21): Jacobian, speed profile, rank test, the distance grows."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import fd_jacobian, near_elbow, random_q
from wbc.robot.capsules import ClosestPair
from wbc.tasks import PoseTask, RepulsionTask, TickContext
from wbc.tasks.repulsion import null_space_basis, repulsion_speed


def _pair(robot, link, local, obstacle_offset):
    fid = robot.frame_id(link)
    p_r = robot.frame_pose(fid).act(np.asarray(local, float))
    p_obj = p_r - np.asarray(obstacle_offset, float)
    L = float(np.linalg.norm(p_r - p_obj))
    return ClosestPair(link, fid, p_r, p_obj, L, (p_r - p_obj) / L)


def test_speed_profile():
    L = np.array([0.0, 0.1, 0.2, 0.3, 0.5])
    np.testing.assert_allclose(repulsion_speed(L, 0.1, 0.3, 0.2), [0.2, 0.2, 0.1, 0.0, 0.0])


def test_jacobian_matches_finite_differences(baxter):
    """The rows follow the material point ``p_r`` of the link: ``dp_r/dq = J_o``."""
    rng = np.random.default_rng(3)
    local = np.array([0.02, 0.05, 0.1])
    q = random_q(baxter, rng)
    baxter.update(q)
    pair = _pair(baxter, "right_upper_forearm", local, [0.0, 0.1, 0.05])
    task = RepulsionTask(baxter, mode="3d")
    ctx = TickContext(0.01, [pair])
    J = task.compute_jacobian(baxter, ctx)
    fid = pair.frame_id
    J_fd = fd_jacobian(baxter, q, lambda: baxter.frame_pose(fid).act(local))
    np.testing.assert_allclose(J, J_fd, atol=1e-6)
    A, b = task.compute_rows(baxter, ctx)
    np.testing.assert_allclose(A, J)
    np.testing.assert_allclose(b, task.speed(pair.distance) * pair.normal)


def test_direction_points_away_from_the_obstacle(baxter):
    pair = _pair(baxter, "right_lower_elbow", [0, 0, 0], [0.0, 0.0, 0.15])
    np.testing.assert_allclose(pair.normal, [0.0, 0.0, 1.0])
    task = RepulsionTask(baxter, mode="3d")
    _, b = task.compute_rows(baxter, TickContext(0.01, [pair]))
    assert b[2] > 0 and abs(b[0]) < 1e-12


def test_far_pairs_give_no_rows(baxter):
    pair = _pair(baxter, "right_lower_elbow", [0, 0, 0], [0.0, 0.0, 0.5])
    A, b = RepulsionTask(baxter).compute_rows(baxter, TickContext(0.01, [pair]))
    assert A.shape == (0, 7) and b.shape == (0,)


@pytest.mark.parametrize("link, local, rank", [
    ("right_upper_shoulder", [0.0, 0.0, 0.2], 0),     # on the s0 axis: cannot move
    ("right_upper_shoulder", [0.1, 0.0, 0.2], 1),     # only s0 moves it
    ("right_lower_shoulder", [0.1, 0.05, 0.0], 2),    # s0 and s1
    ("right_lower_elbow", [0.0, 0.05, 0.0], 3),       # free in 3-D
])
def test_rank_test_and_no_nan_at_every_rank(baxter, rank, link, local):
    """Without a level above, the rank is that of ``J_o`` itself; below rank 3 the
    scalar fallback (A21) is used; the stack's command is finite at every rank."""
    from wbc.stack import Stack, WeightedTask

    pair = _pair(baxter, link, local, [0.05, -0.05, 0.05])
    task = RepulsionTask(baxter)
    A, b = task.compute_rows(baxter, TickContext(0.01, [pair]))
    assert task.last[0][1] == rank
    assert A.shape[0] == (3 if rank == 3 else 1)
    stack = Stack(baxter, [[WeightedTask(task)]])
    q = baxter.neutral()
    cmd = stack.step(q, [pair])
    assert cmd.ok and np.all(np.isfinite(cmd.q_dot))
    if rank > 0:  # the point moves away from the obstacle
        assert pair.normal @ baxter.point_jacobian(pair.frame_id, pair.p_robot) @ cmd.q_dot > 0


def test_below_a_full_pose_task_the_scalar_fallback_is_chosen(baxter):
    """A 7-DOF arm under a 6-D EE task keeps a 1-D null space: rank <= 1, scalar rows."""
    pose = PoseTask(baxter, "right_gripper")
    J_e = pose.compute_jacobian(baxter)
    Z = null_space_basis(J_e, 7)
    assert Z.shape == (7, 1)
    pair = _pair(baxter, "right_lower_elbow", [0.0, 0.05, 0.0], [0.0, -0.1, 0.0])
    task = RepulsionTask(baxter)
    A, _ = task.compute_rows(baxter, TickContext(0.01, [pair], higher_jacobian=J_e))
    assert A.shape[0] == 1 and task.last[0][1] <= 1


def test_distance_grows_under_the_paper_stack(avoid_stack):
    """The elbow moves away from a fixed obstacle while the EE stays put; near the
    base the scalar fallback still moves the point away."""
    stack = avoid_stack
    stack.use_engine("python")   # (repulsion.last: the Python engine's)
    robot = stack.robot
    q, ee0, obstacle = near_elbow(stack, [0.0, 0.1, 0.08])
    dist = []
    for _ in range(200):
        robot.update(q)
        pairs = robot.capsules.closest_pairs(obstacle[None], max_distance=1.0)
        dist.append(pairs[0].distance)
        cmd = stack.step(q, [p for p in pairs if p.distance < stack.repulsion.L_max])
        assert cmd.ok
        assert all(rows == 1 for _, _, rows in stack.repulsion.last)
        q = cmd.q_target
    assert dist[-1] > dist[0] + 0.03
    robot.update(q)
    assert np.linalg.norm(robot.ee_pose().translation - ee0) < 1e-3
