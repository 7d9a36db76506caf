"""Joint limits hold under a target the arm cannot reach: the question pink, mink
and placo users ask most.  The hand is sent up and behind the shoulder, out of reach; the arm
stretches towards it, every joint stays within its position range and under
its velocity limit at every tick, and the command never becomes NaN.

The stack is ``tasks/basic.yaml`` (the problem the benchmark solves with pink
and placo): one level with the EE pose (A17-A18) and a light posture on all
joints, under the hard limits of wbc's QP:

- ``q_min <= q + q' dt <= q_max`` (position, on the integrated command, A30),
- ``|q'| <= v_max`` (velocity).

They are constraints of the QP, not penalties: the pose task gets the best
it can within them.  At the end the hand is as close as the arm allows and
stays there (its velocity goes to zero, no chattering against a limit).  (A
target that stretches the elbow straight, e.g. 1 m behind and 1 m to the
right, does chatter at the velocity limit: the pose task has no damping at a
singularity, pink's ``lm_damping``; reported, not hidden.)

Run:  python examples/joint_limits_unreachable_target.py [--view] [--steps N]
Test: --steps 300
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from _common import TASKS, Viewer, check, parser

import wbc


def main() -> None:
    args = parser(__doc__, steps=400).parse_args()
    stack = wbc.load_stack(TASKS / "basic.yaml")
    robot = stack.robot
    lim = robot.limits
    q = robot.neutral()
    robot.update(q)
    target = pin.SE3(robot.ee_pose())
    target.translation = target.translation + [-0.8, 0.5, 1.0]     # m: up, behind, out of reach
    stack.task("pose").set_target(target)
    view = Viewer(robot, args.view)
    view.sphere("target", target.translation, 0.05, color=0x40A040)

    beyond, too_fast, at_limit, dist = 0.0, 0.0, set(), []
    for _ in range(args.steps):
        cmd = stack.step(q)
        assert cmd.ok and np.isfinite(cmd.q_dot).all(), cmd.message
        q = cmd.q_target
        beyond = max(beyond, np.max(lim.q_min - q), np.max(q - lim.q_max))
        too_fast = max(too_fast, np.max(np.abs(cmd.q_dot) / lim.v_max))
        at_limit |= {n for n, x, lo, hi in zip(robot.joint_names, q, lim.q_min, lim.q_max,
                                               strict=True) if min(x - lo, hi - x) < 1e-6}
        robot.update(q)
        dist.append(np.linalg.norm(target.translation - robot.ee_pose().translation))
        view.show(q, stack.dt)

    print(f"joints at a limit: {sorted(at_limit) or 'none'}; the hand is "
          f"{dist[-1]:.3f} m from the target (was {dist[0]:.3f} m)")
    check("largest position beyond a joint limit", max(beyond, 0.0), "<=", 1e-12, "rad")
    check("largest |q'| / v_max", too_fast, "<=", 1.0 + 1e-9)
    check("joints that reached a limit", len(at_limit), ">=", 1)
    check("hand speed at the end", abs(dist[-1] - dist[-2]) / stack.dt, "<", 1e-3, "m/s")


if __name__ == "__main__":
    main()
