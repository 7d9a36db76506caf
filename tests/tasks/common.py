"""Helpers of the task tests: run a stack closed-loop, robots by file name."""

from __future__ import annotations

import numpy as np

from tests.conftest import ROOT, fd_jacobian, random_q


def run(stack, q: np.ndarray, ticks: int, pairs=None) -> np.ndarray:
    """``ticks`` safe ticks from ``q``, each command integrated exactly
    (``θ_{k+1} = θ_d``); returns the last configuration (robot updated there)."""
    for _ in range(ticks):
        p = pairs(stack.robot, q) if callable(pairs) else ()
        cmd = stack.step(q, p)
        assert cmd.ok, cmd.message
        q = cmd.q_target
    stack.robot.update(q)
    return q


def load(name: str):
    from wbc import load_robot

    robot = load_robot(ROOT / "robots" / name)
    robot.update(robot.neutral())
    return robot


def assert_jacobian_is_the_error_derivative(robot, make, seed: int, n: int = 4,
                                            atol: float = 3e-6) -> None:
    """At ``n`` random configurations (``random_q``, seeded), the task ``make(rng)``
    builds there has ``J = -de/dq`` (the sign convention, finite differences)."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = random_q(robot, rng)
        robot.update(q)
        task = make(rng)
        J = task.compute_jacobian(robot)
        J_fd = -fd_jacobian(robot, q, lambda t=task: t.compute_error(robot))
        np.testing.assert_allclose(J, J_fd, atol=atol)
