"""The stack: safe commands, failure reporting, β, (A30)."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.errors import NoSolutionFound
from wbc.limits import Limit


class _Infeasible(Limit):
    """sum(q') >= 1 and -sum(q') >= 1: no q' satisfies both."""

    def rows(self, robot, ctx):
        C = np.vstack([np.ones(robot.nv), -np.ones(robot.nv)])
        return C, np.array([1.0, 1.0]), np.array([np.inf, np.inf])


def test_unsolvable_tick_holds_position_and_says_why(avoid_stack, caplog):
    stack = avoid_stack
    q = stack.robot.neutral()
    assert stack.step(q).ok
    stack.limits.append(_Infeasible())
    with pytest.raises(NoSolutionFound):
        stack.solve(q)
    cmd = stack.step(q)
    assert not cmd.ok and "level 0" in cmd.message
    np.testing.assert_array_equal(cmd.q_dot, 0.0)
    np.testing.assert_array_equal(cmd.q_target, q)
    assert "holding position" in caplog.text


def test_bad_joint_state_never_gives_a_nan_command(avoid_stack):
    stack = avoid_stack
    q = stack.robot.neutral()
    good = stack.step(q)
    assert good.ok
    bad = q.copy()
    bad[2] = np.nan
    cmd = stack.step(bad)
    assert not cmd.ok and "non-finite" in cmd.message
    assert np.all(np.isfinite(cmd.q_target)) and np.all(np.isfinite(cmd.q_dot))
    np.testing.assert_array_equal(cmd.q_target, q)   # the last good state is held
    with pytest.raises(ValueError, match="shape"):
        stack.solve(q[:3])


def test_no_earlier_state_and_a_nan_is_a_clear_error(tmp_path):
    from tests.conftest import ROOT
    from wbc.stack import load_stack

    stack = load_stack(ROOT / "tasks" / "avoid.yaml")
    with pytest.raises(ValueError, match="no safe command"):
        stack.step(np.full(7, np.nan))


def test_command_is_the_position_target_of_a30(avoid_stack):
    stack = avoid_stack
    q = stack.robot.neutral()
    stack.robot.update(q)
    import pinocchio as pin

    T = pin.SE3(stack.robot.ee_pose())
    T.translation = T.translation + [0.02, 0.0, 0.0]
    stack.pose.set_target(T)
    cmd = stack.step(q)
    np.testing.assert_allclose(cmd.q_target, q + cmd.q_dot * stack.dt)
    assert np.abs(cmd.q_dot).max() > 1e-3


def test_beta_follows_the_nearest_pair(avoid_stack):
    stack = avoid_stack
    robot = stack.robot
    robot.update(robot.neutral())
    elbow = robot.frame_pose(robot.frame_id("right_lower_elbow")).translation
    for offset, expected in ((0.5, 1.0), (0.0, 0.0)):
        pts = (elbow + [0.0, 0.11 + offset, 0.0])[None]
        pairs = robot.capsules.closest_pairs(pts, max_distance=1.0)
        stack.step(robot.neutral(), pairs)
        L = pairs[0].distance
        L_min, L_max = stack.repulsion.L_min, stack.repulsion.L_max
        assert stack.last_beta == pytest.approx(
            np.clip((L - L_min) / (L_max - L_min), 0.0, 1.0))
        assert (expected == 1.0) == (L >= L_max)


def test_posture_reference_can_be_the_grasp_posture(avoid_stack):
    stack = avoid_stack
    robot = stack.robot
    q = robot.neutral() + 0.1
    stack.set_posture_reference(q)
    posture = next(wt.task for wt in stack.levels[1] if type(wt.task).__name__ == "PostureTask")
    np.testing.assert_allclose(posture.reference, q[posture.index])
    robot.update(q)
    np.testing.assert_allclose(posture.compute_error(robot), 0.0)
