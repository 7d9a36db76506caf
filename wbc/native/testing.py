"""Helpers to compare the native tick with the Python reference (tests, benchmarks).

:func:`twins` loads one stack YAML twice, one stack per engine, so both see the
same sequence of ticks (each keeps its own proxsuite warm starts);
:func:`random_case` draws a joint configuration, an EE target (pose and
velocity) and obstacle points; :func:`tick_both` runs one tick on both and
returns the two commands.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from wbc.robot.capsules import ClosestPair
from wbc.stack import Command, Stack, load_stack


def twins(path: str | Path) -> tuple[Stack, Stack]:
    """The stack of ``path`` twice: ``(python, native)``."""
    a = load_stack(path)
    b = load_stack(path)
    a.use_engine("python")
    b.use_engine("native")
    a.solver.diagnostics = True
    return a, b


@dataclass
class Case:
    q: np.ndarray
    target: pin.SE3
    velocity: np.ndarray | None
    points: np.ndarray


def random_case(rng: np.random.Generator, stack: Stack, *, outside: float = 0.0,
                target_step: float = 0.05, moving: bool | None = None,
                n_points: int = 3, spread: float = 0.25) -> Case:
    """Joints uniform in their range (widened by ``outside`` of it on each side),
    a target near the EE pose there (``target_step`` m, ~4x that in rad), maybe a
    target velocity, and ``n_points`` obstacle points around the arm."""
    robot = stack.robot
    lo, hi = robot.limits.q_min, robot.limits.q_max
    q = lo + (hi - lo) * rng.uniform(-outside, 1.0 + outside, robot.nv)
    robot.update(q)
    T = pin.SE3(robot.ee_pose())
    T.translation = T.translation + rng.normal(0.0, target_step, 3)
    T.rotation = T.rotation @ pin.exp3(rng.normal(0.0, 4 * target_step, 3))
    if moving is None:
        moving = bool(rng.integers(2))
    v = rng.normal(0.0, 0.1, 6) if moving else None
    A, B = robot.capsules.world_segments()
    centres = 0.5 * (A + B)
    pick = centres[rng.integers(len(centres), size=n_points)]
    pts = pick + rng.normal(0.0, spread, (n_points, 3))
    return Case(q, T, v, pts)


def pairs_for(stack: Stack, case: Case, max_distance: float = np.inf,
              per: str = "link") -> list[ClosestPair]:
    """The closest pairs of the case's points at its configuration."""
    stack.robot.update(case.q)
    return stack.robot.capsules.closest_pairs(case.points, per=per, max_distance=max_distance)


#: links rigidly attached to Baxter's EE: their points cannot move in the null
#: space of the pose task (|J_o Z| ~ 1e-16, rank 0), so a level below solves an
#: equation whose coefficient is rounding noise, regularised by ε = 1e-10: the
#: answer carries ~noise/ε ~ 1e-7 of it, in either engine
EE_RIGID = ("right_wrist", "right_gripper_base_link")


def pairs_at(stack: Stack, q: np.ndarray, distances, rng: np.random.Generator,
             rigid: bool = False) -> list[ClosestPair]:
    """One pair per listed distance ``L`` (m), on distinct links at ``q``: the
    robot point on a capsule surface, the obstacle ``L`` away along the surface
    normal (each pair is what ``closest_pairs`` gives for that point alone).
    ``rigid``: on the EE-rigid links only, else on the others."""
    robot = stack.robot
    robot.update(q)
    caps = robot.capsules
    A, B = caps.world_segments()
    pool = [i for i, n in enumerate(caps.link_names) if (n in EE_RIGID) == rigid]
    links = rng.permutation(pool)[:len(distances)]
    out = []
    for li, L in zip(links, distances, strict=False):
        c = int(np.flatnonzero(caps.capsule_link == li)[0])
        axis = B[c] - A[c]
        d = rng.normal(size=3)
        d -= d.dot(axis) * axis / max(axis.dot(axis), 1e-12)
        d /= np.linalg.norm(d)
        p_r = A[c] + rng.uniform(0.2, 0.8) * axis + caps.radius[c] * d
        out.append(ClosestPair(caps.links[c], int(caps.frame_ids[c]), p_r, p_r + L * d,
                               float(L), d))
    return sorted(out, key=lambda p: p.distance)


def tick_both(a: Stack, b: Stack, case: Case, pairs: list[ClosestPair],
              q_ref: np.ndarray | None = None, cold: bool = False) -> tuple[Command, Command]:
    """One tick on both stacks (``cold``: both forget their warm starts first)."""
    for s in (a, b):
        if s.pose is not None:
            s.pose.set_target(case.target, case.velocity)
    if cold:
        a.solver.reset()
        b._native.reset()
    return a.step(case.q, pairs, q_ref), b.step(case.q, pairs, q_ref)


def qp_ran(a: Stack) -> bool:
    """Whether the Python stack's last tick ran an iterative QP (not only closed forms)."""
    return any(i > 0 for i in a.solver.info.iterations)


# YAML pieces of the test stacks (tests/native; ROBOT: the robot file's path)
#: level 1: the EE pose and a light posture on the seven arm joints (the bench's basic case)
ARM_POSE_LEVEL = """
robot: ROBOT
levels:
  - tasks:
      - type: pose
      - type: posture
        weight: 1.0e-3
        joints: [right_s0, right_s1, right_e0, right_e1, right_w0, right_w1, right_w2]
"""
#: level 1: a posture holding three joints; level 2 starts with the repulsion (1 - beta)
HELD_ARM_REPULSION = """
robot: ROBOT
levels:
  - tasks:
      - type: posture
        joints: [right_s0, right_e0, right_w2]
        gain: 2.0
  - tasks:
      - type: repulsion
        weight: 1 - beta
"""
#: the joint position and velocity boxes
BOX_LIMITS = """constraints:
  - type: joint_position
  - type: joint_velocity
"""
