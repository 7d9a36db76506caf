"""The native tick computes in the stack's own ``pin.Model`` / ``pin.Data``:
``stack.robot`` is current after it, and ``stack.update(q)`` followed by a
tick at the same ``q`` computes the forward kinematics once."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from wbc.native.testing import twins


@pytest.fixture(scope="module")
def stacks(request):
    return twins(request.config.rootpath / "tasks" / "avoid.yaml")


def _random_q(robot, rng):
    lo, hi = robot.limits.q_min, robot.limits.q_max
    return lo + (hi - lo) * rng.uniform(size=robot.nv)


def _reference(robot, q):
    ref = robot.model.createData()
    pin.computeJointJacobians(robot.model, ref, q)
    pin.updateFramePlacements(robot.model, ref)
    return ref


def test_robot_current_after_a_tick(stacks):
    """After a native tick at q, stack.robot is where pinocchio puts it at q (an
    independent forward kinematics): every joint, its Jacobians, the EE frame
    and the capsules' frames (the EE pose and ``capsules.world_segments()``)."""
    _, b = stacks
    robot = b.robot
    rng = np.random.default_rng(31)
    frames = {robot.ee_frame_id, *map(int, robot.capsules.frame_ids)}
    for _ in range(10):
        q = _random_q(robot, rng)
        b.pose.set_target(pin.SE3.Identity())
        b.step(q)
        assert robot.q is q
        ref = _reference(robot, q)
        for j in range(robot.model.njoints):
            np.testing.assert_allclose(robot.data.oMi[j].homogeneous, ref.oMi[j].homogeneous,
                                       atol=1e-12, rtol=0)
        for fid in frames:
            np.testing.assert_allclose(robot.data.oMf[fid].homogeneous,
                                       ref.oMf[fid].homogeneous, atol=1e-12, rtol=0)
        fid = robot.ee_frame_id
        np.testing.assert_allclose(robot.frame_jacobian(fid),
                                   pin.getFrameJacobian(robot.model, ref, fid, pin.LOCAL),
                                   atol=1e-12, rtol=0)


def test_update_places_every_frame(stacks):
    """``stack.update(q)`` is ``robot.update(q)``: every frame placed, also right
    after a tick at the same q (which placed only its own)."""
    _, b = stacks
    robot = b.robot
    rng = np.random.default_rng(33)
    for tick_first in (False, True):
        q = _random_q(robot, rng)
        if tick_first:
            b.step(q)
        b.update(q)
        ref = _reference(robot, q)
        for fid in range(robot.model.nframes):
            np.testing.assert_allclose(robot.data.oMf[fid].homogeneous,
                                       ref.oMf[fid].homogeneous, atol=1e-12, rtol=0)


def test_update_then_step_reuses_the_kinematics(stacks):
    """``stack.update(q)`` then a tick at ``q`` (the same values): the tick does
    not recompute the kinematics (a marked frame survives it); another ``q``, or
    a ``robot.update`` in between, makes the tick compute them again."""
    a, b = stacks
    robot = b.robot
    rng = np.random.default_rng(32)
    q = _random_q(robot, rng)
    # a frame the tick places (a capsule's) but no task reads (getFrameJacobian
    # recomputes the frame it is asked for, the EE's)
    fid = next(int(f) for f in robot.capsules.frame_ids if f != robot.ee_frame_id)
    a.update(q)
    b.update(q)                              # the EE pose at q, from the native engine
    np.testing.assert_allclose(robot.ee_pose().homogeneous, a.robot.ee_pose().homogeneous,
                               atol=1e-12, rtol=0)
    b.pose.set_target(robot.ee_pose())
    mark = pin.SE3(np.eye(3), np.array([9.0, 9.0, 9.0]))

    def marked() -> bool:
        return np.allclose(robot.data.oMf[fid].translation, mark.translation)

    robot.data.oMf[fid] = mark
    b.solve(q.copy())                        # the same values: reused
    assert marked()
    b.solve(q + 1e-3)                        # another q: recomputed
    assert not marked()
    b.update(q)
    robot.update(q + 1e-3)                   # the Python model moved meanwhile
    b.solve(q)
    np.testing.assert_allclose(robot.data.oMf[fid].homogeneous,
                               a.robot.data.oMf[fid].homogeneous, atol=1e-12, rtol=0)


def test_python_stack_update(stacks):
    a, _ = stacks
    q = a.robot.q_ref + 0.1
    a.update(q)
    assert a.robot.q is not None and np.array_equal(a.robot.q, q)
