"""How the stack poses a level's rows and builds the command (issue 21's survivors 1 and 5).

Independent references: the weighted least squares of one level, solved by
numpy on the stacked rows, and the command of (A30) ``θ_d = θ_ref + q' dt``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wbc.stack import Stack, WeightedTask
from wbc.tasks import PoseTask, PostureTask


def _shared_level(robot, weight: np.ndarray, w_posture: float = 0.05) -> tuple[Stack, PoseTask]:
    """One level: the EE pose task with per-row ``weight`` and a posture task on
    every joint, no limits (the numpy reference below has none either)."""
    pose = PoseTask(robot, robot.config.ee_frame, gain=4.0, weight=weight)
    posture = PostureTask(robot, robot.joint_names, gain=1.0,
                          reference=robot.neutral() + 0.3)
    return Stack(robot, [[WeightedTask(pose), WeightedTask(posture, w_posture)]], dt=0.01), pose


def _weighted_lstsq(parts, eps: float) -> np.ndarray:
    """argmin sum_k |sqrt(w_k) (A_k x - b_k)|^2 + eps |x|^2, by numpy's lstsq."""
    A = np.vstack([np.sqrt(w)[:, None] * A for A, b, w in parts])
    b = np.concatenate([np.sqrt(w) * b for A, b, w in parts])
    n = A.shape[1]
    A = np.vstack([A, np.sqrt(eps) * np.eye(n)])
    b = np.concatenate([b, np.zeros(n)])
    return np.linalg.lstsq(A, b, rcond=None)[0]


def test_a_pose_task_s_row_weights_trade_its_rows_against_a_shared_level(baxter):
    """The pose task's per-row weights enter the level's least squares: q' is the
    weighted solution (and differs from the unweighted one by far more than the
    tolerance), for the rows of a task that shares its level with another."""
    q = baxter.neutral()
    baxter.update(q)
    target = baxter.ee_pose() * pin.SE3(pin.exp3(np.array([0.3, -0.2, 0.1])),
                                        np.array([0.04, -0.03, 0.05]))
    weight = np.array([1.0, 1.0, 1.0, 0.02, 0.02, 0.02])   # position over orientation
    out = {}
    for name, w in (("weighted", weight), ("unit", np.ones(6))):
        stack, pose = _shared_level(baxter, w)
        pose.set_target(target)
        qd = stack.solve(q)
        baxter.update(q)
        rows = [(*pose.compute_rows(baxter), w)]
        for wt in stack.levels[0][1:]:
            A, b = wt.task.compute_rows(baxter)
            rows.append((A, b, np.full(len(b), wt.weight)))
        ref = _weighted_lstsq(rows, stack.solver.regularization)
        np.testing.assert_allclose(qd, ref, atol=1e-6)
        out[name] = qd
    assert np.abs(out["weighted"] - out["unit"]).max() > 0.05


def test_the_command_integrates_from_q_ref_not_from_the_measured_joints(avoid_stack):
    """(A30) with the carry's reference: ``q_target = q_ref + q' dt`` exactly, and the
    limits hold on that command, for a ``q_ref`` that differs from ``q``."""
    stack = avoid_stack
    robot = stack.robot
    q = robot.neutral()
    robot.update(q)
    T = pin.SE3(robot.ee_pose())
    T.translation = T.translation + np.array([0.03, -0.02, 0.01])
    stack.pose.set_target(T)
    q_ref = q + np.array([0.02, -0.015, 0.01, 0.025, -0.02, 0.015, -0.01])
    cmd = stack.step(q, q_ref=q_ref)
    assert cmd.ok, cmd.message
    assert np.abs(cmd.q_dot).max() > 1e-3
    np.testing.assert_array_equal(cmd.q_target, q_ref + cmd.q_dot * stack.dt)
    assert np.abs(cmd.q_target - (q + cmd.q_dot * stack.dt)).max() > 0.009
    # a joint next to its upper limit in q_ref (not in q): the box holds on q_ref + q' dt
    q_ref2 = q.copy()
    q_ref2[3] = robot.limits.q_max[3] - 1e-4
    T2 = pin.SE3(robot.ee_pose())
    stack.pose.set_target(T2)
    cmd2 = stack.step(q, q_ref=q_ref2)
    assert cmd2.ok, cmd2.message
    assert cmd2.q_target[3] <= robot.limits.q_max[3] + 1e-9
    np.testing.assert_array_equal(cmd2.q_target, q_ref2 + cmd2.q_dot * stack.dt)
