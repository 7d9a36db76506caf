"""Pose task (A17-A18): Jacobian vs finite differences, zero error, convergence,
(A31-A32); world axes; masked axes left to the lower levels."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tests.conftest import fd_jacobian, random_q
from wbc import ConfigError
from wbc.tasks import PoseTask


def _task(robot, q, offset=(0.05, -0.04, 0.03), rot=0.2):
    robot.update(q)
    task = PoseTask(robot, "right_gripper", gain=2.0)
    target = robot.ee_pose() * pin.SE3(pin.exp3(np.array([rot, -rot, 0.5 * rot])), np.zeros(3))
    target.translation = target.translation + np.asarray(offset)
    task.set_target(target)
    return task


def test_jacobian_matches_finite_differences(baxter):
    """``de/dq = -J`` for the SE(3) log error (fixed target)."""
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = random_q(baxter, rng)
        task = _task(baxter, q)
        baxter.update(q)
        J = task.compute_jacobian(baxter)
        J_fd = -fd_jacobian(baxter, q, lambda t=task: t.compute_error(baxter))
        np.testing.assert_allclose(J, J_fd, atol=2e-6)
        A, _ = task.compute_rows(baxter)
        np.testing.assert_allclose(A, J, atol=1e-12)


@pytest.mark.parametrize("axes", ["local", "world"])
def test_feed_forward_cancels_a_moving_target(baxter, axes):
    """With ``J q' = Jlog ν_d`` and zero gain, a target moving at ``x'_d`` keeps e constant
    (in world axes with ``[v_d; Jlog3(E^T) ω_d]``)."""
    q = baxter.neutral()
    task = _task(baxter, q)
    task.axes = axes
    task.gain[:] = 0.0
    v = np.array([0.1, -0.05, 0.02, 0.3, -0.2, 0.1])
    task.set_target(task.target, v)
    baxter.update(q)
    A, b = task.compute_rows(baxter)
    e0 = task.compute_error(baxter)
    qd = np.linalg.lstsq(A, b, rcond=None)[0]
    dt = 1e-6
    moved = pin.SE3(task.target)
    moved.translation = moved.translation + v[:3] * dt
    moved.rotation = pin.exp3(v[3:] * dt) @ moved.rotation
    task.set_target(moved, v)
    baxter.update(q + qd * dt)
    np.testing.assert_allclose(task.compute_error(baxter), e0, atol=1e-9)


def test_zero_error_gives_zero_command(baxter):
    from wbc.stack import Stack, WeightedTask

    q = baxter.neutral()
    baxter.update(q)
    task = PoseTask(baxter, "right_gripper")
    task.set_target(baxter.ee_pose())
    stack = Stack(baxter, [[WeightedTask(task)]])
    np.testing.assert_allclose(stack.solve(q), 0.0, atol=1e-9)
    np.testing.assert_allclose(task.compute_error(baxter), 0.0, atol=1e-12)


def test_closed_loop_converges_and_lyapunov_never_increases(baxter):
    """(A31-A32): with the EE task solved exactly, ``V = e^T e / 2`` decreases."""
    from wbc.stack import Stack, WeightedTask

    q = baxter.neutral()
    task = _task(baxter, q, offset=(0.08, 0.05, -0.06), rot=0.3)
    stack = Stack(baxter, [[WeightedTask(task)]], dt=0.01)
    V = []
    for _ in range(400):
        qd = stack.solve(q)
        V.append(0.5 * float(task.compute_error(baxter) @ task.compute_error(baxter)))
        q = q + qd * 0.01
    assert V[-1] < 1e-6 * V[0]  # (1 - K dt)^(2*400) = 9.6e-8
    assert np.all(np.diff(V) <= 1e-15)
    # the rate is the gain's: e(t) = e0 exp(-K t), so V ~ exp(-2 K t)
    ratio = V[100] / V[0]
    assert np.isclose(ratio, (1 - 2.0 * 0.01) ** 200, rtol=0.05)


def test_offset_moves_the_desired_position(baxter):
    q = baxter.neutral()
    baxter.update(q)
    task = PoseTask(baxter, "right_gripper")
    task.set_target(baxter.ee_pose())
    task.set_offset(np.array([0.0, 0.02, 0.0]))
    e = task.compute_error(baxter)
    # the EE-frame translation error is R^T Δx (no rotation error)
    np.testing.assert_allclose(e[:3], baxter.ee_pose().rotation.T @ [0.0, 0.02, 0.0], atol=1e-12)
    np.testing.assert_allclose(e[3:], 0.0, atol=1e-12)


def test_a_six_vector_gain_is_linear_then_angular(baxter):
    """``K_e = [k_v (xyz), k_ω (xyz)]``: the rows ask ``b = K_e e`` with ``e = [e_v; e_ω]``,
    and solved exactly for one tick, a gain with no angular part moves the position
    error and leaves the orientation error where it was (to second order)."""
    q = baxter.neutral()
    K = np.array([1.0, 2.0, 3.0, 0.0, 0.0, 0.0])
    target = _task(baxter, q).target
    task = PoseTask(baxter, "right_gripper", gain=K)
    task.set_target(target)
    baxter.update(q)
    e0 = task.compute_error(baxter)
    assert np.abs(e0[:3]).min() > 1e-3 and np.abs(e0[3:]).min() > 1e-3
    A, b = task.compute_rows(baxter)
    np.testing.assert_allclose(b, K * e0, atol=1e-12)
    qd = np.linalg.lstsq(A, b, rcond=None)[0]
    dt = 1e-3
    baxter.update(q + qd * dt)
    e1 = task.compute_error(baxter)
    np.testing.assert_allclose((e1 - e0) / dt, -K * e0, atol=2e-3)
    assert np.abs(e1[3:] - e0[3:]).max() < 1e-6


def test_world_axes_jacobian(baxter):
    """World axes: ``e = [p_d - p; log3(R_d R^T)]``, ``de/dq = -J`` exactly."""
    rng = np.random.default_rng(2)
    for _ in range(3):
        q = random_q(baxter, rng)
        baxter.update(q)
        task = _task(baxter, q)
        task.axes = "world"
        J = task.compute_jacobian(baxter)
        J_fd = -fd_jacobian(baxter, q, lambda t=task: t.compute_error(baxter))
        np.testing.assert_allclose(J, J_fd, atol=3e-6)


@pytest.mark.parametrize("axes", ["local", "world"])
def test_a_masked_axis_is_left_to_the_lower_levels(baxter, axes):
    """Position on top (rotation masked), an orientation task below: the rotation
    converges too.  Weighting the rotation rows 1e-6 instead would still fix it."""
    from wbc import OrientationTask, Stack

    q = baxter.neutral()
    baxter.update(q)
    top = PoseTask(baxter, mask=[1, 1, 1, 0, 0, 0], axes=axes)
    top.set_target(baxter.ee_pose())
    R_d = pin.exp3(np.array([0.3, -0.2, 0.25])) @ baxter.ee_pose().rotation
    below = OrientationTask(baxter, target=R_d, axes=axes)
    assert top.compute_rows(baxter)[0].shape == (3, 7)
    q = _run(Stack(baxter, [[top], [below]]), q, 400)
    np.testing.assert_allclose(baxter.ee_pose().rotation, R_d, atol=1e-4)
    np.testing.assert_allclose(baxter.ee_pose().translation, top.target.translation, atol=1e-6)
    # the same with the rotation weighted (not removed): level 1 keeps it
    q = baxter.neutral()
    weighted = PoseTask(baxter, axis_weights=[1, 1, 1, 1e-6, 1e-6, 1e-6], axes=axes)
    weighted.set_target(top.target)
    below.set_target(R_d)
    _run(Stack(baxter, [[weighted], [below]]), q, 100)
    assert np.linalg.norm(pin.log3(baxter.ee_pose().rotation.T @ R_d)) > 0.1


def test_world_pose_converges_on_its_own(baxter):
    from wbc import Stack

    q = baxter.neutral()
    task = _task(baxter, q, offset=(0.04, 0.03, -0.05), rot=0.2)
    task.axes = "world"
    e0 = np.abs(task.compute_error(baxter)).max()
    _run(Stack(baxter, [[task]]), q, 500)   # e = e0 (1 - K dt)^k, K = 2/s
    assert np.abs(task.compute_error(baxter)).max() < 1.05 * e0 * 0.98 ** 500


def test_a_frame_that_does_not_exist_names_the_close_ones(baxter):
    with pytest.raises(ConfigError) as exc:
        PoseTask(baxter, "right_gripper_bas")
    assert "right_gripper_base" in str(exc.value) and exc.value.field == "frame"


def _run(stack, q, n):
    from tests.tasks.common import run

    return run(stack, q, n)


def test_converges_under_a_higher_level(baxter):
    """Level 0 holds the wrist roll (w2); the pose task below still gets its six
    rows from the six joints left."""
    from wbc import PostureTask, Stack

    q = baxter.neutral()
    task = _task(baxter, q, offset=(0.03, -0.02, 0.04), rot=0.15)
    hold = PostureTask(baxter, ["right_w2"], gain=2.0)
    q1 = _run(Stack(baxter, [[hold], [task]]), q, 600)
    np.testing.assert_allclose(task.compute_error(baxter), 0.0, atol=1e-5)
    assert q1[hold.index][0] == q[hold.index][0]
