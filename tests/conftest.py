"""Shared fixtures: the Baxter right arm and the paper's stack."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture()
def baxter():
    from wbc.robot import load_robot

    robot = load_robot(ROOT / "robots" / "baxter.yaml")
    robot.update(robot.neutral())
    return robot


@pytest.fixture()
def avoid_stack():
    from wbc.stack import load_stack

    return load_stack(ROOT / "tasks" / "avoid.yaml")


def random_q(robot, rng: np.random.Generator, shrink: float = 0.9) -> np.ndarray:
    """A random configuration inside the joint limits (shrunk about their centre)."""
    lo, hi = robot.limits.q_min, robot.limits.q_max
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * shrink
    return mid + half * rng.uniform(-1.0, 1.0, size=robot.nv)


def fd_jacobian(robot, q: np.ndarray, f, eps: float = 1e-7) -> np.ndarray:
    """Forward-difference Jacobian of ``f()`` (read from ``robot`` after
    ``robot.update``) along the configuration manifold: column k is
    ``(f(q ⊕ eps e_k) - f(q)) / eps`` (``robot.integrate``: ``q + eps e_k`` when
    nq = nv); restores ``robot`` at ``q``."""
    robot.update(q)
    f0 = np.asarray(f(), dtype=float)
    J = np.zeros((f0.size, robot.nv))
    for k in range(robot.nv):
        dq = np.zeros(robot.nv)
        dq[k] = eps
        robot.update(robot.integrate(q, dq))
        J[:, k] = (np.asarray(f(), dtype=float) - f0) / eps
    robot.update(q)
    return J


def near_elbow(stack, offset) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The stack's robot at its reference posture, with an obstacle point at
    ``offset`` (m, world) from the lower elbow: ``(q, ee0, obstacle)``."""
    robot = stack.robot
    q = robot.neutral()
    robot.update(q)
    ee0 = robot.ee_pose().translation.copy()
    elbow = robot.frame_pose(robot.frame_id("right_lower_elbow")).translation
    return q, ee0, elbow + np.asarray(offset, dtype=float)
