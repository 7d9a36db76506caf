"""From a depth frame to obstacle points to repulsion: a depth camera sees Baxter
and a ball beside its elbow; perception removes the robot itself, finds the
ball, and gives the closest robot-obstacle pairs that the paper's stack repels.

Perception (``tasks/perception.yaml``, NOTES section 4, docs/perception.md):
depth pixels -> world points -> voxels -> self filter (the robot's capsules
placed at the frame's joint configuration) -> EE exclusion regions -> clusters
-> the hidden side of each cluster fitted (a sphere or capsule along the
camera's rays) -> the closest pair ``(p_r, p_obj)`` and ``L`` per link.  The
stack is ``tasks/avoid.yaml``: repulsion (A19-A21) weighted ``1 - β`` (A29)
under the EE pose (A17-A18).

The frames are rendered from an analytic scene (:mod:`wbc.perception.synthetic`:
the robot drawn as its capsules, the ball, the floor; Kinect-like noise and
dropouts) at 10 Hz; between frames the last frame's points are measured
against the arm at the current joints (``Perception.pairs_at``).

Run:  python examples/depth_camera_avoidance.py [--view] [--steps N]
Test: --steps 100
"""

from __future__ import annotations

import numpy as np
from _common import TASKS, Viewer, check, parser

import wbc
from wbc.perception import Perception
from wbc.perception import synthetic as syn

BALL_R = 0.06          # m
CAMERA = syn.look_at((2.2, -1.6, 0.55), (0.55, -0.45, 0.2))   # the scenario's Kinect
K = syn.kinect(160, 120)                                     # 160 x 120 pixels, 45 deg


def frame(perception: Perception, q: np.ndarray, ball, t: float, seq: int, rng):
    """A noisy depth frame of the robot at ``q`` (and the ball, if any) and the floor."""
    sf = perception.self_filter
    sf.update(q)
    A, B, r = sf.body_capsules_world()
    shapes = (syn.robot_capsules(sf.A, sf.B, sf.arm.radius) + syn.robot_capsules(A, B, r)
              + [syn.Plane((0.0, 0.0, 1.0), -0.925)] + ([syn.Sphere(ball, BALL_R)] if ball
                                                          is not None else []))
    depth = syn.sensor(syn.render(K, CAMERA, shapes), K, rng, sigma=0.0015, dropout=0.01)
    return syn.frame(depth, K, CAMERA, t=t, seq=seq)


def true_distance(robot, ball: np.ndarray) -> float:
    """The arm's capsules to the ball's surface (m), at the last ``robot.update``."""
    pairs = robot.capsules.closest_pairs(ball[None], max_distance=2.0)
    return min(p.distance for p in pairs) - BALL_R


def main() -> None:
    args = parser(__doc__, steps=150).parse_args()
    stack = wbc.load_stack(TASKS / "avoid.yaml")
    robot = stack.robot
    perception = Perception(robot, TASKS / "perception.yaml")
    rng = np.random.default_rng(0)
    q = robot.neutral()
    robot.update(q)
    ball = robot.frame_pose(robot.frame_id("right_lower_elbow")).translation + [0.0, 0.24, 0.0]
    empty = perception.update(frame(perception, q, None, 0.0, 0, rng), q)   # the robot alone
    L0 = true_distance(robot, ball)
    view = Viewer(robot, args.view)
    view.sphere("ball", ball, BALL_R)

    worst = 0.0
    for k in range(args.steps):
        if k % 10 == 0:                          # a new camera frame, 10 Hz
            res = perception.update(frame(perception, q, ball, k * stack.dt, k, rng), q)
            pairs = res.pairs
        else:
            pairs = perception.pairs_at(q)       # the last frame's obstacle, the arm now
        seen = min((p.distance for p in pairs), default=np.inf)
        worst = max(worst, abs(seen - true_distance(robot, ball)))
        cmd = stack.step(q, pairs)
        assert cmd.ok, cmd.message
        q = cmd.q_target
        robot.update(q)
        view.show(q, stack.dt)

    L1 = true_distance(robot, ball)
    print(f"robot alone: {len(empty.points)} obstacle voxels left by the self filter; "
          f"ball to arm: {L0:.3f} m at the start, {L1:.3f} m at the end")
    check("obstacle pairs with the robot alone in view", len(empty.pairs), "<=", 0)
    check("perceived vs true distance, worst", worst, "<", 0.03, "m")
    check("ball to arm at the end", L1, ">=", 0.09, "m")      # L_min 0.10, less a voxel


if __name__ == "__main__":
    main()
