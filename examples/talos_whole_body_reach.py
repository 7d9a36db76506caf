"""Whole-body control of a floating-base humanoid (Talos, example-robot-data): both
feet fixed, the centre of mass over the support polygon, the right hand
reaching forward and down; the pelvis (a free-flyer: six velocities with no
limit) moves to make it possible.

The stack is ``tasks/humanoid.yaml`` on ``robots/talos.yaml`` (38 velocities):

- level 1, contacts: each sole's 6-D pose held, ``J_foot q' = K e_foot`` (A17);
- level 2, balance: the CoM in x and y, ``J_com,xy q' = K (c_d - c)_xy``, its
  target the middle of the two soles (the height is left free);
- level 3, the right hand's position (its orientation left free);
- level 4, the half-sitting posture of every joint, lightly;
- hard: joint position and velocity limits on the 32 joints (none on the base).

The support polygon is the convex hull of the two soles, each a rectangle
0.21 m x 0.138 m about its sole frame (x from -0.11 to +0.10 m, y +-0.069 m:
the contact points of TSID's Talos examples).  Printed: how far the base moved,
the hand's error, how far the feet slid (a fraction of a millimetre: the
first-order integration ``q ⊕ q' dt`` of the whole body's motion, which the feet's
gain takes back), the CoM's margin inside the polygon.

Run:  python examples/talos_whole_body_reach.py [--view] [--steps N]
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from _common import TASKS, Viewer, check, parser
from scipy.spatial import ConvexHull

import wbc
from wbc.profiles import min_jerk, min_jerk_derivatives

REACH = np.array([0.30, -0.05, -0.30])     # m, world: from the hand's start
DURATION = 2.0                             # s
SOLE = [(0.10, 0.069), (0.10, -0.069), (-0.11, 0.069), (-0.11, -0.069)]   # m, sole frame


def support_margin(robot, com_xy: np.ndarray) -> float:
    """Signed distance (m) of the CoM inside the feet's convex hull (> 0: inside)."""
    corners = [robot.frame_pose(robot.frame_id(f)).act(np.array([x, y, 0.0]))[:2]
               for f in ("left_foot", "right_foot") for x, y in SOLE]
    hull = ConvexHull(np.array(corners))
    # each facet: n . p + d <= 0 inside, |n| = 1
    return float(-np.max(hull.equations[:, :2] @ com_xy + hull.equations[:, 2]))


def main() -> None:
    args = parser(__doc__, steps=250).parse_args()
    stack = wbc.load_stack(TASKS / "humanoid.yaml")
    robot = stack.robot
    q = robot.neutral()
    robot.update(q)
    feet = {f: pin.SE3(robot.frame_pose(robot.frame_id(f))) for f in ("left_foot", "right_foot")}
    middle = 0.5 * (feet["left_foot"].translation + feet["right_foot"].translation)
    com, hand = stack.task("com"), stack.task("hand")
    com.set_target(middle)                    # z is masked: only x, y count
    start = robot.frame_pose(robot.frame_id("right_hand")).translation.copy()
    target = start + REACH
    view = Viewer(robot, args.view)
    view.sphere("target", target, 0.03, color=0x40A040)

    slide = 0.0
    for k in range(args.steps):
        s = k * stack.dt / DURATION          # a minimum-jerk path, with its velocity
        hand.set_target(start + min_jerk(s) * REACH, min_jerk_derivatives(s)[0] / DURATION * REACH)
        cmd = stack.step(q)
        assert cmd.ok, cmd.message
        q = cmd.q_target
        robot.update(q)
        slide = max(slide, max(np.linalg.norm(pin.log6(feet[f].actInv(
            robot.frame_pose(robot.frame_id(f)))).vector) for f in feet))
        view.show(q, stack.dt)

    c = com.current(robot)
    print(f"the pelvis moved {np.linalg.norm(q[:3] - robot.neutral()[:3]) * 100:.1f} cm; "
          f"CoM at ({c[0]:.3f}, {c[1]:.3f}) m, soles' middle ({middle[0]:.3f}, "
          f"{middle[1]:.3f}) m")
    check("hand position error", np.linalg.norm(hand.compute_error(robot)), "<", 1e-3, "m")
    check("largest foot slide (6-D)", slide, "<", 5e-4, "m|rad")
    check("CoM margin inside the support polygon", support_margin(robot, c[:2]), ">", 0.05,
          "m")


if __name__ == "__main__":
    main()
