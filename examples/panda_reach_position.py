"""A Panda (example-robot-data) reaches a point with a position-only task above a
posture task: the posture gets every direction the position leaves.

The stack, built in Python:

- level 1: the hand's position, ``J_p q' = v_d + K (p_d - p)`` (3 rows, world
  axes; the orientation is not asked for, so it is left to level 2);
- level 2: the "ready" posture of all seven joints, ``q' = K_r (θ_ref ⊖ θ)``
  (A22-A23), solved in the null space of level 1 (strict priority);
- hard: joint position limits on ``q + q' dt`` and joint velocity limits.

What strict priority means, measured: at the end the position error is ~0, and
the posture error has no component left in the four directions that do not
move the hand (``Z^T e_r ≈ 0``, ``Z`` the null space of ``J_p``): the posture is
as close to "ready" as the reach allows.

Run:  python examples/panda_reach_position.py [--view] [--steps N]
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import scipy.linalg
from _common import ROOT, Viewer, check, parser

import wbc

TARGET = np.array([0.45, 0.30, 0.25])    # m, world: in front, to the left, lower


def main() -> None:
    args = parser(__doc__, steps=400).parse_args()
    robot = wbc.load_robot(ROOT / "examples" / "robots" / "panda.yaml")
    reach = wbc.PositionTask(robot, "hand", target=TARGET, gain=5.0, name="reach")
    posture = wbc.PostureTask(robot, joints=robot.joint_names, gain=3.0)
    stack = wbc.Stack(robot, [[reach], [posture]],
                      limits=[wbc.JointPositionLimit(robot), wbc.JointVelocityLimit(robot)],
                      dt=0.01)
    q = robot.neutral()
    robot.update(q)
    R0 = robot.ee_pose().rotation.copy()
    view = Viewer(robot, args.view)
    view.sphere("target", TARGET, 0.02, color=0x40A040)

    inside = True
    for _ in range(args.steps):
        cmd = stack.step(q)
        assert cmd.ok, cmd.message
        q = cmd.q_target
        inside &= bool(np.all((q >= robot.limits.q_min) & (q <= robot.limits.q_max)))
        view.show(q, stack.dt)

    robot.update(q)
    J = reach.compute_jacobian(robot)
    Z = scipy.linalg.null_space(J)                       # 7 x 4: what level 1 leaves
    e_r = posture.compute_error(robot)
    turned = np.linalg.norm(pin.log3(R0.T @ robot.ee_pose().rotation))
    print(f"the hand turned by {np.degrees(turned):.1f} deg (the posture's choice); "
          f"posture error {np.linalg.norm(e_r):.3f} rad")
    check("final position error", np.linalg.norm(reach.compute_error(robot)), "<", 1e-4, "m")
    check("posture error in the free directions |Z^T e_r|", np.linalg.norm(Z.T @ e_r), "<",
          1e-3, "rad")
    check("joints within their limits", float(inside), ">=", 1.0)


if __name__ == "__main__":
    main()
