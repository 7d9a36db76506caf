"""Centre-of-mass task on the floating-base Talos: exact Jacobian, masked axes,
convergence alone and under both feet fixed (whole-body control)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tests.conftest import fd_jacobian
from tests.tasks.common import load, run
from wbc import ComTask, JointPositionLimit, JointVelocityLimit, PoseTask, PostureTask, Stack


@pytest.fixture(scope="module")
def talos():
    return load("talos.yaml")


def test_jacobian_matches_finite_differences(talos):
    rng = np.random.default_rng(6)
    q = talos.random_configuration(rng)
    talos.update(q)
    task = ComTask(talos, target=[0.1, 0.0, 0.8])
    J = task.compute_jacobian(talos)
    assert J.shape == (3, 38)
    J_fd = -fd_jacobian(talos, q, lambda: task.compute_error(talos))
    np.testing.assert_allclose(J, J_fd, atol=2e-6)
    # the base's translation moves the CoM one to one (world-aligned at identity)
    masked = ComTask(talos, target=[0.1, 0.0, 0.8], mask=[True, True, False])
    np.testing.assert_allclose(masked.compute_jacobian(talos), J[:2])


def test_converges_on_its_own(talos):
    q = talos.neutral()
    talos.update(q)
    task = ComTask(talos, gain=5.0)
    c0 = task.current(talos)
    task.set_target(c0 + [0.03, -0.02, -0.05])
    run(Stack(talos, [[task], [PostureTask(talos, talos.joint_names[1:], gain=1.0)]]), q, 300)
    np.testing.assert_allclose(task.current(talos), task.target, atol=1e-5)


def test_converges_with_both_feet_fixed_on_the_top_level(talos):
    """Feet held (level 0), the CoM moved over the left foot in x-y (level 1, the
    height left free), the posture below: the CoM gets there, the feet never move
    and every joint stays inside its limits."""
    q = talos.neutral()
    talos.update(q)
    feet = []
    for f in ("left_foot", "right_foot"):
        t = PoseTask(talos, f, gain=10.0)
        t.set_target(pin.SE3(talos.frame_pose(talos.frame_id(f))))
        feet.append(t)
    com = ComTask(talos, mask=[True, True, False], gain=4.0)
    left = talos.frame_pose(talos.frame_id("left_foot")).translation
    com.set_target([left[0], 0.5 * left[1], 0.0])
    posture = PostureTask(talos, talos.joint_names[1:], gain=1.0)
    stack = Stack(talos, [feet, [com], [posture]],
                  [JointPositionLimit(talos), JointVelocityLimit(talos)])
    lo, hi = talos.limits.q_min, talos.limits.q_max
    for _ in range(300):
        cmd = stack.step(q)
        assert cmd.ok, cmd.message
        q = cmd.q_target
        qv = talos.dof_positions(q)
        assert np.all(qv >= lo - 1e-9) and np.all(qv <= hi + 1e-9)
    talos.update(q)
    np.testing.assert_allclose(com.current(talos)[:2], com.target[:2], atol=1e-4)
    for t in feet:
        np.testing.assert_allclose(t.compute_error(talos), 0.0, atol=1e-7)
    assert np.linalg.norm(q[3:7]) == pytest.approx(1.0, abs=1e-12)   # a unit quaternion
