"""Baxter's right arm, the paper's stack: the hand holds its pose while a ball
comes at the elbow, the elbow gives way, and the arm recovers its posture when
the ball has gone.

The stack is ``tasks/avoid.yaml`` (A16-A30), a strict-priority QP over the
joint velocities:

- level 1, the EE pose (A17-A18): ``J_e q' = x'_d + K_e e_x``;
- level 2, the repulsion of the robot point closest to the obstacle (A19-A21),
  weight ``1 - β``, and the S1/E1/W1 posture recovery (A22-A23), weight ``β``,
  with ``β = clip((L - L_min)/(L_max - L_min), 0, 1)`` (A29);
- hard: joint position limits on ``q + q' dt`` and joint velocity limits.

The ball (radius 5 cm) is seen as points on its surface.  At rest the arm
would let it in (the printed "distance if the arm stayed"); with the stack the
elbow keeps clear of ``L_min`` and the hand stays within a millimetre or two.

Run:  python examples/baxter_avoid_obstacle.py [--view] [--steps N]
Test: --steps 450
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from _common import TASKS, Viewer, check, parser, sphere_points

import wbc

RADIUS = 0.05   # m, the ball


def ball_center(t: float, elbow: np.ndarray) -> np.ndarray:
    """Comes from 0.6 m to 0.17 m beside the elbow in 2 s, stays 1 s, leaves in 2 s (m)."""
    near, far = elbow + [0.0, 0.17, 0.05], elbow + [0.0, 0.7, 0.05]
    a = np.clip(min(t / 2.0, (5.0 - t) / 2.0), 0.0, 1.0)
    return far + (0.5 - 0.5 * np.cos(np.pi * a)) * (near - far)


def main() -> None:
    args = parser(__doc__, steps=800).parse_args()
    stack = wbc.load_stack(TASKS / "avoid.yaml")
    robot, pose = stack.robot, stack.task("pose")
    q = robot.neutral()
    robot.update(q)
    target = pin.SE3(robot.ee_pose())       # hold the hand where it is
    pose.set_target(target)
    elbow = robot.frame_pose(robot.frame_id("right_lower_elbow")).translation.copy()
    rest = min(p.distance for p in robot.capsules.closest_pairs(
        sphere_points(ball_center(2.5, elbow), RADIUS), max_distance=1.0))
    view = Viewer(robot, args.view)

    L_min, ee_dev, betas = np.inf, 0.0, []
    for k in range(args.steps):
        points = sphere_points(ball_center(k * stack.dt, elbow), RADIUS)
        pairs = robot.capsules.closest_pairs(points, max_distance=0.5)   # at q
        L_min = min([L_min] + [p.distance for p in pairs])
        cmd = stack.step(q, pairs)
        assert cmd.ok, cmd.message
        q = cmd.q_target
        robot.update(q)
        ee_dev = max(ee_dev, np.linalg.norm(target.translation - robot.ee_pose().translation))
        betas.append(cmd.beta)
        view.sphere("ball", ball_center(k * stack.dt, elbow), RADIUS)
        view.show(q, stack.dt)

    rec = stack.task("posture")
    print(f"distance if the arm stayed: {rest:.3f} m; smallest beta: {min(betas):.2f}")
    check("closest arm-ball distance", L_min, ">=", 0.10, "m")       # L_min of avoid.yaml
    check("hand deviation from its pose", ee_dev, "<", 3e-3, "m")
    if args.steps >= 800:   # 3 s after the ball left: the posture task has taken over
        check("beta at the end", betas[-1], ">=", 1.0)
        check("S1/E1/W1 error to the reference", np.abs(rec.compute_error(robot)).max(),
              "<", 0.05, "rad")


if __name__ == "__main__":
    main()
