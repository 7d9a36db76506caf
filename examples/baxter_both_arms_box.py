"""Both of Baxter's arms (14 joints) hold a box between the hands and carry it up,
while a ball comes at the left elbow and the elbow gives way.

The stack is ``tasks/both_arms.yaml`` on ``robots/baxter_both_arms.yaml``:

- level 1, the arms keep apart: self-collision repulsion between the capsules
  of the two forearms, wrists and grippers, ``n^T (J_a - J_b) q' = h(L) v_max``
  (the scalar form of (A21) between two links, both moving);
- level 2, the grip: the left hand's pose in the right hand's frame held at
  what it is at the first tick (the box between them: a relative pose task),
  and the right hand's pose in the world (where the box goes, (A17-A18));
- level 3, the repulsion from the ball (A19-A21), weight ``1 - β``, the
  posture recovery of both arms (A22-A23), weight ``β`` (A29), a light damping;
- hard: joint position and velocity limits.

The grip and the box leave the arms two directions; the elbow avoids within
them.  The grip holds within a millimetre: what it loses is the first-order
integration (``q + q' dt``, (A30)) of the fast null-space motion of the
avoidance (0.5-0.7 rad/s at the left E0), which its gain (5 1/s) takes back.

Run:  python examples/baxter_both_arms_box.py [--view] [--steps N]
Test: --steps 300
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from _common import TASKS, Viewer, check, parser, sphere_points

import wbc
from wbc.profiles import min_jerk, min_jerk_derivatives

#: a grasp posture (rad): the hands 0.4 m apart at 5 cm above the table's
#: height, grippers down (found with position and orientation tasks); the
#: left arm is the right one mirrored (s0, e0, w0, w2 change sign)
RIGHT = {"s0": 0.807, "s1": -0.694, "e0": 0.109, "e1": 1.064, "w0": -0.09, "w1": 1.205,
         "w2": 0.124}
MIRROR = {"s0": -1, "s1": 1, "e0": -1, "e1": 1, "w0": -1, "w1": 1, "w2": -1}
RADIUS = 0.05       # m, the ball
LIFT = np.array([0.0, 0.05, 0.10])     # m, where the box goes (world), in 2 s


def main() -> None:
    args = parser(__doc__, steps=400).parse_args()
    stack = wbc.load_stack(TASKS / "both_arms.yaml")
    robot = stack.robot
    grasp = {f"right_{j}": v for j, v in RIGHT.items()} | {
        f"left_{j}": MIRROR[j] * v for j, v in RIGHT.items()}
    q = np.array([grasp[n] for n in robot.joint_names])
    robot.update(q)
    stack.set_posture_reference(q)          # recover the grasp posture, not the model's
    box, grip = stack.task("box"), stack.task("grip")
    start = pin.SE3(robot.frame_pose(robot.frame_id("right_hand")))
    elbow = robot.frame_pose(robot.frame_id("left_lower_elbow")).translation.copy()
    near, far = elbow + [0.0, 0.16, 0.0], elbow + [0.0, 0.6, 0.0]    # from the left side
    view = Viewer(robot, args.view)

    worst_grip, L_obst, L_arms = 0.0, np.inf, np.inf
    for k in range(args.steps):
        t = k * stack.dt
        a, da = min_jerk(t / 2.0), min_jerk_derivatives(t / 2.0)[0] / 2.0   # 1, 1/s
        target = pin.SE3(start.rotation, start.translation + a * LIFT)
        box.set_target(target, np.r_[da * LIFT, 0.0, 0.0, 0.0])     # pose, twist (m/s, rad/s)
        b = np.clip(t / 3.0, 0.0, 1.0)                              # the ball: in 3 s, stays
        ball = far + (0.5 - 0.5 * np.cos(np.pi * b)) * (near - far)
        pairs = robot.capsules.closest_pairs(sphere_points(ball, RADIUS), max_distance=0.5)
        L_obst = min([L_obst] + [p.distance for p in pairs])
        cmd = stack.step(q, pairs)
        assert cmd.ok, cmd.message
        q = cmd.q_target
        robot.update(q)
        worst_grip = max(worst_grip, np.abs(grip.compute_error(robot)).max())
        L_arms = min(L_arms, min(stack.task("arms_apart").distances(robot).values()))
        view.sphere("ball", ball, RADIUS)
        view.show(q, stack.dt)

    check("largest grip error (relative pose)", worst_grip, "<", 1e-3, "m|rad")
    check("box pose error at the end", np.abs(box.compute_error(robot)).max(), "<", 1e-4,
          "m|rad")
    check("closest arm-ball distance", L_obst, ">=", 0.10, "m")     # the repulsion's L_min
    check("closest distance between the arms", L_arms, ">=", 0.05, "m")


if __name__ == "__main__":
    main()
