"""Issue 16's near-singular repros: max |q'| and max |Δq'| per tick, with the
near-singular damping off (the old behaviour) and on (the defaults).

    .venv/bin/python tools/singular_repro.py [--engine python|native]

1. ``tasks/avoid.yaml``: from the neutral posture the EE target moves at
   0.2 m/s toward the workspace edge (1 m out along the reach), with an
   obstacle point fixed 0.12 m from the lower elbow (β = 0, the scalar
   repulsion row ``n^T J_o N`` under the 6-D EE task).
2. ``tasks/basic.yaml`` at the elbow singularity: the elbow (``right_e1``)
   straight, the EE target 5 cm further out along the arm (unreachable).
3. The same with the EE task alone in its level (basic.yaml's light posture
   on every joint is itself a Tikhonov term, λ² = 1e-3).

Perfect tracking (A30): ``q_{k+1} = q_k + q'_k dt``; 3 s at 100 Hz.  A third
row per case adds a joint acceleration limit (4 rad/s^2, ``tasks/carry.yaml``'s
shoulder/elbow value).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin

from wbc.qp.hierarchy import DAMPING_MAX, DAMPING_THRESHOLD
from wbc.stack import Stack, load_stack

ROOT = Path(__file__).resolve().parents[1]


def _run(stack, q, target_at, obstacle_at, ticks: int):
    qds = []
    robot = stack.robot
    for k in range(ticks):
        robot.update(q)
        T, v = target_at(k, robot)
        stack.pose.set_target(T, v)
        pairs = []
        if obstacle_at is not None:
            pairs = robot.capsules.closest_pairs(obstacle_at[None], max_distance=1.0)
        cmd = stack.step(q, pairs)
        qds.append(cmd.q_dot.copy())
        q = q + cmd.q_dot * stack.dt
    Q = np.array(qds)
    dQ = np.abs(np.diff(Q, axis=0))
    flips = int(np.sum((np.sign(Q[1:]) * np.sign(Q[:-1]) < 0) & (dQ > 0.5)))
    jumps = np.flatnonzero(dQ.max(axis=1) > 1.0)
    first = float((jumps[0] + 1) * stack.dt) if len(jumps) else float("nan")
    return float(np.abs(Q).max()), float(dQ.max()), flips, first


def _load(name: str, a_max: float | None):
    if a_max is None:
        return load_stack(ROOT / "tasks" / name)
    text = (ROOT / "tasks" / name).read_text().replace("../robots/", str(ROOT / "robots") + "/")
    text = text.replace("  - type: joint_velocity\n", "  - type: joint_velocity\n"
                        f"  - type: joint_acceleration\n    a_max: {a_max}\n")
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
        f.write(text)
    return load_stack(f.name)


def avoid_case(engine: str, s0: float, lmax: float, reach: float = 1.0,
               a_max: float | None = None) -> tuple:
    stack = _load("avoid.yaml", a_max)
    stack.solver.damping_threshold, stack.solver.damping_max = s0, lmax
    stack.use_engine(engine)
    robot = stack.robot
    q = robot.neutral()
    robot.update(q)
    ee0 = robot.ee_pose()
    out = ee0.translation - robot.frame_pose(robot.frame_id("right_upper_shoulder")).translation
    out /= np.linalg.norm(out)
    elbow = robot.frame_pose(robot.frame_id("right_lower_elbow")).translation
    obstacle = elbow + np.array([0.0, 0.0, 0.12])
    speed = 0.2

    def target(k, robot):
        s = min(speed * k * stack.dt, reach)
        vel = np.r_[out * speed, 0, 0, 0] if s < reach else np.zeros(6)
        return pin.SE3(ee0.rotation, ee0.translation + s * out), vel

    return _run(stack, q, target, obstacle, 300)


def basic_case(engine: str, s0: float, lmax: float, a_max: float | None = None,
               posture: bool = True) -> tuple:
    stack = _load("basic.yaml", a_max)
    if not posture:   # the EE task alone in its level (no light posture: no Tikhonov term)
        stack = Stack(stack.robot, [[stack.pose]], stack.limits, dt=stack.dt)
    stack.solver.damping_threshold, stack.solver.damping_max = s0, lmax
    stack.use_engine(engine)
    robot = stack.robot
    q = robot.neutral()
    q[robot.joint_names.index("right_e1")] = 0.0   # the elbow straight: singular
    robot.update(q)
    ee0 = robot.ee_pose()
    out = ee0.translation - robot.frame_pose(robot.frame_id("right_upper_shoulder")).translation
    out /= np.linalg.norm(out)
    goal = pin.SE3(ee0.rotation, ee0.translation + 0.05 * out)
    return _run(stack, q, lambda k, robot: (goal, None), None, 300)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--engine", default="python", choices=["python", "native"])
    a = ap.parse_args()
    print(f"engine {a.engine}; damping sigma_0 = {DAMPING_THRESHOLD}, lambda_max = {DAMPING_MAX}")
    print(f"{'case':<50} {'max|qd| rad/s':>14} {'max|dqd|/tick':>14} {'flips':>6} "
          f"{'first jump s':>12}")
    def pose_only(*args, **kw):
        return basic_case(*args, posture=False, **kw)

    for name, case in (("avoid.yaml reach + elbow", avoid_case),
                       ("basic.yaml elbow straight", basic_case),
                       ("basic.yaml, pose task alone", pose_only)):
        for label, s0, lm, am in (("before (off)", 0.0, 0.0, None),
                                  ("after", DAMPING_THRESHOLD, DAMPING_MAX, None),
                                  ("after + a_max 4 rad/s^2", DAMPING_THRESHOLD, DAMPING_MAX,
                                   4.0)):
            m, d, f, first = case(a.engine, s0, lm, a_max=am)
            print(f"{name + ' ' + label:<50} {m:14.3f} {d:14.3f} {f:6d} {first:12.2f}")
    print("(flips: joint-ticks where q' changes sign by > 0.5 rad/s; first jump: the "
          "first tick with |dq'| > 1 rad/s)")


if __name__ == "__main__":
    main()
