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
