"""One stack two ways: ``tasks/carry.yaml`` loaded, and the same stack written in
Python from task and limit objects (as pink's ``solve_ik`` is used); both give
the same commands, tick by tick, to the bit.

The stack (the carry's: the paper's (A16-A30) with a joint acceleration limit):

- level 1: the EE pose (A17-A18), ``K_e`` = 5 1/s;
- level 2: repulsion (A19-A21), weight ``1 - β``, and the S1/E1/W1 posture
  (A22-A23), weight ``β``; β (A29) from the repulsion's ``L_min``, ``L_max``;
- hard: joint position, velocity and acceleration limits, ``|q'_k - q'_{k-1}|
  <= a_max dt`` (braking before the position limits).

The hand moves 0.2 m on a minimum-jerk line while a ball comes at the elbow.
Measured: the largest difference between the two stacks' commands, that β
went through the blend, and the largest joint acceleration against ``a_max``.

Run:  python examples/yaml_and_python_stack.py [--view] [--steps N]
Test: --steps 150
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from _common import ROBOTS, TASKS, Viewer, check, parser, sphere_points

import wbc
from wbc.profiles import min_jerk, min_jerk_derivatives

A_MAX = {"right_s0": 8.0, "right_s1": 8.0, "right_e0": 8.0, "right_e1": 8.0,
         "right_w0": 16.0, "right_w1": 16.0, "right_w2": 16.0}   # rad/s^2, as carry.yaml
MOVE = np.array([0.0, 0.2, 0.0])                                 # m, world, in 2 s


def python_stack() -> wbc.Stack:
    """``tasks/carry.yaml`` written in Python."""
    robot = wbc.load_robot(ROBOTS / "baxter.yaml")
    pose = wbc.PoseTask(robot, gain=5.0, name="pose")
    rep = wbc.RepulsionTask(robot, L_min=0.10, L_max=0.50, v_max=0.5, mode="auto",
                            rank_threshold=1e-3, name="repulsion")
    posture = wbc.PostureTask(robot, ["right_s1", "right_e1", "right_w1"], gain=1.0)
    limits = [wbc.JointPositionLimit(robot), wbc.JointVelocityLimit(robot),
              wbc.JointAccelerationLimit(robot, A_MAX, braking=True)]
    return wbc.Stack(robot, [[pose], [(rep, "1 - beta"), (posture, "beta")]], limits=limits,
                     dt=0.01, blend=[rep])


def main() -> None:
    args = parser(__doc__, steps=300).parse_args()
    stacks = [wbc.load_stack(TASKS / "carry.yaml"), python_stack()]
    robot = stacks[0].robot
    q = robot.neutral()
    robot.update(q)
    start = pin.SE3(robot.ee_pose())
    ball = robot.frame_pose(robot.frame_id("right_lower_elbow")).translation + [0.0, 0.6, 0.05]
    view = Viewer(robot, args.view)

    qs, differ, betas, acc, qd_prev = [q, q], 0.0, [], 0.0, np.zeros(robot.nv)
    a_max = np.array([A_MAX[n] for n in robot.joint_names])
    for k in range(args.steps):
        t = k * 0.01
        target = pin.SE3(start.rotation, start.translation + min_jerk(t / 2.0) * MOVE)
        velocity = np.r_[min_jerk_derivatives(t / 2.0)[0] / 2.0 * MOVE, np.zeros(3)]
        ball_t = ball - [0.0, 0.5 * min(t / 2.0, 1.0), 0.0]       # 0.5 m closer in 2 s
        cmds = []
        for s, qk in zip(stacks, qs, strict=True):
            s.task("pose").set_target(target, velocity)
            s.robot.update(qk)
            pairs = s.robot.capsules.closest_pairs(sphere_points(ball_t, 0.05), max_distance=0.6)
            cmds.append(s.step(qk, pairs))
        assert all(c.ok for c in cmds), [c.message for c in cmds]
        differ = max(differ, np.abs(cmds[0].q_dot - cmds[1].q_dot).max())
        acc = max(acc, np.max(np.abs(cmds[0].q_dot - qd_prev) / (0.01 * a_max)))
        qd_prev = cmds[0].q_dot
        betas.append(cmds[0].beta)
        qs = [c.q_target for c in cmds]
        view.sphere("ball", ball_t, 0.05)
        view.show(qs[0], 0.01)

    print(f"beta went from {max(betas):.2f} down to {min(betas):.2f}")
    check("largest command difference, YAML vs Python", differ, "<=", 0.0, "rad/s")
    check("smallest beta", min(betas), "<", 0.9)
    check("largest joint acceleration / a_max", acc, "<=", 1.0 + 1e-9)


if __name__ == "__main__":
    main()
