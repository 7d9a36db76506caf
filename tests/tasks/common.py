"""Helpers of the task tests: run a stack closed-loop, robots by file name."""

from __future__ import annotations

import numpy as np

from tests.conftest import ROOT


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
