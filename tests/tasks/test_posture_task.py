"""Posture task (A22-A23): Jacobian, rows, and recovery once the obstacle is gone."""

from __future__ import annotations

import numpy as np
import pytest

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
    # and it came back: to 1.7 mrad in 6 s, still closing (it was < 1 mrad before
    # the near-singular damping: at the reference posture the recovery rows'
    # projection on the EE task's null space |S N| is 4e-12, so the last
    # millirads return at the damped gain σ/λ² instead of 1/σ)
    assert dev[-1] < 2e-3 and dev[-1] < 0.7 * dev[600]
    assert max(ee_err) < 2e-3             # the hand kept its place


def test_any_joint_continuous_and_floating(tmp_path):
    """The error is ``θ_ref ⊖ θ``: the short way round a continuous joint, a
    twist for a free-flyer; the Jacobian its exact derivative."""
    import math

    from tests.robot.models import toy_yaml
    from tests.tasks.common import load
    from wbc import load_robot

    toy = load_robot(toy_yaml(tmp_path))
    task = PostureTask(toy, ["j2", "j3"], gain=2.0)
    assert task.index.tolist() == [1, 2] and task.q_index.tolist() == [1, 2, 3]
    q = toy.neutral()
    j2 = toy.joints["j2"]
    q[j2.idx_q:j2.idx_q + 2] = [math.cos(-3.0), math.sin(-3.0)]
    task.reference[:2] = [math.cos(3.0), math.sin(3.0)]
    toy.update(q)
    # from -3 rad to 3 rad: 0.283 rad back through pi, not 6 rad forward through 0
    assert task.compute_error(toy)[0] == pytest.approx(6.0 - 2 * math.pi, abs=1e-12)
    J_fd = -fd_jacobian(toy, q, lambda: task.compute_error(toy))
    np.testing.assert_allclose(task.compute_jacobian(toy), J_fd, atol=1e-6)
    talos = load("talos.yaml")
    task = PostureTask(talos, ["root_joint", "torso_1_joint"], gain=1.0)
    q = talos.random_configuration(np.random.default_rng(1))
    talos.update(q)
    assert task.compute_rows(talos)[0].shape == (7, 38)
    J_fd = -fd_jacobian(talos, q, lambda: task.compute_error(talos))
    np.testing.assert_allclose(task.compute_jacobian(talos), J_fd, atol=1e-6)


def test_converges_the_short_way_round_a_continuous_joint(tmp_path):
    import math

    from tests.robot.models import toy_yaml
    from wbc import JointPositionLimit, JointVelocityLimit, Stack, load_robot

    toy = load_robot(toy_yaml(tmp_path))
    task = PostureTask(toy, ["j1", "j2"], gain=3.0)
    task.reference[:] = [1.9, math.cos(-3.0), math.sin(-3.0)]   # j1 near its 2.0 limit
    stack = Stack(toy, [[task]], [JointPositionLimit(toy), JointVelocityLimit(toy)])
    q = toy.neutral()   # j2 at 2.5 rad: the way to -3 is forward, through pi
    angles = []
    for _ in range(500):
        cmd = stack.step(q)
        assert cmd.ok
        q = cmd.q_target
        angles.append(math.atan2(q[2], q[1]))
        assert q[0] <= 2.0 and abs(np.hypot(q[1], q[2]) - 1.0) < 1e-12
    assert angles[-1] == pytest.approx(-3.0, abs=1e-5) and q[0] == pytest.approx(1.9, abs=1e-5)
    assert max(angles) > 3.1      # it went through pi, not back through 0
    assert min(a for a in angles if a > 0) >= 2.5 - 1e-9


def test_duplicate_joints_are_an_error(baxter):
    from wbc import ConfigError

    with pytest.raises(ConfigError, match="listed twice"):
        PostureTask(baxter, ["right_s1", "right_s1"])


def test_all_from_python_is_every_joint_but_the_floating_base(baxter):
    from tests.conftest import ROOT
    from wbc import ConfigError
    from wbc.robot import load_robot

    talos = load_robot(ROOT / "robots" / "talos.yaml")
    task = PostureTask(talos, "all")                       # as `joints: all` in YAML
    assert task.joints == [j for j in talos.joint_names if j != talos.floating_joint]
    assert "root_joint" not in task.joints and len(task.index) == talos.nv - 6
    assert PostureTask(baxter, "all").joints == list(baxter.joint_names)
    with pytest.raises(ConfigError, match="a list of joint names or 'all'.*'right_s1'"):
        PostureTask(baxter, "right_s1")                        # not ['r', 'i', 'g', ...]
