"""Self-collision repulsion between the capsules of Baxter's two arms."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tests.conftest import fd_jacobian
from tests.tasks.common import load, run
from wbc import ConfigError, DampingTask, PoseTask, SelfCollisionTask, Stack

LEFT = ["left_lower_forearm", "left_wrist", "left_gripper_base_link"]
RIGHT = ["right_lower_forearm", "right_wrist", "right_gripper_base_link"]


@pytest.fixture(scope="module")
def arms():
    return load("baxter_both_arms.yaml")


def _hands_close(robot, gap=0.12):
    """Both arms' reference posture with the hands moved to ``gap`` (m) apart in
    y (the arms' s0 joints turned in), found by a position task on each hand."""
    q = robot.neutral()
    robot.update(q)
    tasks = []
    for side, sign in (("left_hand", 1.0), ("right_hand", -1.0)):
        t = PoseTask(robot, side, mask=[1, 1, 1, 0, 0, 0], axes="world")
        M = pin.SE3(robot.frame_pose(robot.frame_id(side)))
        M.translation = M.translation * [1.0, 0.0, 1.0] + [0.1, sign * gap / 2, 0.0]
        t.set_target(M)
        tasks.append(t)
    return run(Stack(robot, [tasks]), q, 300)


def test_distance_jacobian_matches_finite_differences(arms):
    q = _hands_close(arms, 0.25)
    task = SelfCollisionTask(arms, groups=(LEFT, RIGHT), L_max=1.0)
    J = task.compute_jacobian(arms)
    assert J.shape == (9, 14)

    def distances():
        d = task.distances(arms)
        return [d[p] for p in task.link_pairs]

    J_fd = fd_jacobian(arms, q, distances, eps=1e-7)
    np.testing.assert_allclose(J, J_fd, atol=2e-5)
    # the speed profile of (A.3): v_max at L_min and below, 0 at L_max
    L = np.array(distances())
    np.testing.assert_allclose(task.compute_error(arms),
                               0.2 * np.clip((1.0 - L) / (1.0 - 0.05), 0.0, 1.0))


def test_pushes_the_hands_apart_on_its_own(arms):
    q = _hands_close(arms, 0.12)
    task = SelfCollisionTask(arms, groups=(LEFT, RIGHT), L_min=0.05, L_max=0.15, v_max=0.2)
    before = min(task.distances(arms).values())
    assert before < 0.1
    # damping below: the directions the pairs leave free stay at rest
    # (400 ticks: the pairs' nearly parallel rows are near-singular, damped, and
    # converge more slowly than the 200 ticks they took undamped)
    run(Stack(arms, [[task], [DampingTask(arms)]]), q, 400)
    after = task.distances(arms)
    # h(L) v_max -> 0 at L_max: the distance converges to it from below
    assert 0.15 - 1e-3 <= min(after.values()) <= 0.15
    assert np.all(task.compute_error(arms) < 2e-3)


def test_keeps_the_hands_apart_above_a_reaching_task(arms):
    """Level 0 the self-collision, level 1 both hands reaching for one point:
    they come as close as L_max allows and never nearer."""
    q = _hands_close(arms, 0.4)
    task = SelfCollisionTask(arms, groups=(LEFT, RIGHT), L_min=0.05, L_max=0.15)
    reach = []
    for side in ("left_hand", "right_hand"):
        t = PoseTask(arms, side, mask=[1, 1, 1, 0, 0, 0], axes="world", gain=2.0)
        M = pin.SE3(arms.frame_pose(arms.frame_id(side)))
        M.translation = M.translation * [1.0, 0.0, 1.0]    # both at y = 0
        t.set_target(M)
        reach.append(t)
    stack = Stack(arms, [[task], reach])
    closest = []
    for _ in range(300):
        cmd = stack.step(q)
        assert cmd.ok
        q = cmd.q_target
        arms.update(q)
        closest.append(min(task.distances(arms).values()))
    assert min(closest) > 0.14 and closest[-1] < 0.16


def test_bad_links(arms):
    with pytest.raises(ConfigError) as exc:
        SelfCollisionTask(arms, pairs=[("left_wrist", "right_wristt")])
    assert exc.value.field == "pairs[0][1]" and exc.value.value == "right_wristt"
    with pytest.raises(ConfigError, match="itself"):
        SelfCollisionTask(arms, pairs=[("left_wrist", "left_wrist")])


def test_converges_under_a_higher_level(arms):
    """Level 0 holds the right arm still; the self-collision below (the left arm's
    links against the right gripper: 3 rows for the left arm's 7 joints) moves the
    left arm alone until the pairs are out of reach."""
    from wbc import PostureTask

    q = _hands_close(arms, 0.12)
    right = PostureTask(arms, [j for j in arms.joint_names if j.startswith("right")], gain=1.0)
    right.set_reference_configuration(q)
    task = SelfCollisionTask(arms, groups=(LEFT, ["right_gripper_base_link"]), L_min=0.05,
                             L_max=0.15)
    assert min(task.distances(arms).values()) < 0.1
    q1 = run(Stack(arms, [[right], [task], [DampingTask(arms)]]), q, 300)   # rate 2/s
    assert 0.15 - 1e-3 <= min(task.distances(arms).values()) <= 0.15
    np.testing.assert_allclose(q1[right.index], q[right.index], atol=1e-12)
