"""Learn a motion from demonstrations and replay it on Baxter's arm, generalised
to a new start and goal.

Four demonstrations of one reaching arc (different durations, sensor noise, a
per-demo wobble) are fused by Gaussian Mixture Regression (Appendix B) and
encoded as a DMP on one phase (A1-A10: the transformation system with a moving
goal, the phase ``s`` of (A3), the Gaussian basis (A4-A5)); ``learn_move`` does
both.  The DMP then starts from where the hand is and goes to a goal 10 cm
further, tracked by a two-level stack: the EE pose (A17-A18) gets the DMP's
position and velocity each tick (``x'_d + K_e e_x``, the orientation held);
below it the S1/E1/W1 posture recovery (A22-A23) and a light damping of all
joints (``q' = 0``, weight 0.01, as ``tasks/both_arms.yaml`` has).  Without the
damping, this 0.4 m reach leaves the posture rows ill-conditioned in the one
direction the pose leaves (it barely moves S1/E1/W1) and they drive it
bang-bang at the velocity limit (E0 at +-1.5 rad/s every tick).

Measured: how far the learned rollout is from the path the demonstrations were
made from (its shape, recovered from noisy demos), how far the hand lags
behind the DMP, and the final distance to the new goal.

Run:  python examples/dmp_from_demonstrations.py [--view] [--steps N]
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from _common import ROBOTS, Viewer, check, parser

import wbc
from wbc.learning import learn_move
from wbc.profiles import min_jerk

A, B = np.array([0.65, -0.70, -0.10]), np.array([0.80, -0.35, 0.05])   # m, world


def arc(u: np.ndarray) -> np.ndarray:
    """The true path (m): A to B with a 10 cm bump up, at rest at both ends."""
    m = np.array([min_jerk(x) for x in u])
    return A + np.outer(m, B - A) + np.outer(np.sin(np.pi * m), [0.0, 0.0, 0.10])


def demonstrations(n: int = 4, seed: int = 1) -> list[tuple]:
    """``(t, position, None, None)``: no orientation, no force (a Move stage)."""
    rng = np.random.default_rng(seed)
    demos = []
    for i in range(n):
        T = 3.0 * rng.uniform(0.85, 1.15)
        t = np.linspace(0.0, T, 150 + 20 * i)      # 50-60 Hz
        u = t / T
        wobble = np.outer(np.sin(np.pi * u) ** 2, rng.normal(0.0, 0.004, 3))
        demos.append((t, arc(u) + wobble + rng.normal(0.0, 0.001, (len(t), 3)), None, None))
    return demos


def main() -> None:
    args = parser(__doc__, steps=400).parse_args()
    demos = demonstrations()
    stage = learn_move(demos)
    learned = stage.rollout(dt=0.01)
    shape_err = np.linalg.norm(learned.position - arc(learned.progress.clip(0, 1)), axis=1)

    robot = wbc.load_robot(ROBOTS / "baxter.yaml")
    pose = wbc.PoseTask(robot, gain=5.0)
    stack = wbc.Stack(robot, [[pose], [wbc.PostureTask(robot), (wbc.DampingTask(robot), 0.01)]],
                      limits=[wbc.JointPositionLimit(robot), wbc.JointVelocityLimit(robot)])
    q = robot.neutral()
    robot.update(q)
    R = robot.ee_pose().rotation.copy()
    start = robot.ee_pose().translation.copy()
    goal = start + (B - A) + [0.0, 0.10, 0.0]       # the demos' displacement, 10 cm further
    stage.reset(start=start, goal=goal)
    view = Viewer(robot, args.view)
    view.sphere("goal", goal, 0.02, color=0x40A040)

    lag = 0.0
    for _ in range(args.steps):
        s = stage.step(stack.dt)                   # the DMP's tick: position, velocity
        pose.set_target(pin.SE3(R, s.position), np.r_[s.velocity, 0.0, 0.0, 0.0])
        lag = max(lag, np.linalg.norm(robot.ee_pose().translation - s.position))
        cmd = stack.step(q)
        assert cmd.ok, cmd.message
        q = cmd.q_target
        robot.update(q)
        view.show(q, stack.dt)

    print(f"learned from {len(demos)} demos; duration {stage.duration:.2f} s")
    check("learned path vs the true arc, RMS", np.sqrt(np.mean(shape_err**2)), "<", 5e-3, "m")
    check("hand behind the DMP, max", lag, "<", 2e-3, "m")
    check("hand to the new goal at the end", np.linalg.norm(robot.ee_pose().translation - goal),
          "<", 2e-3, "m")


if __name__ == "__main__":
    main()
