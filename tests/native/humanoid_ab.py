"""The whole body's A/B check, shared by the tests of the native engine's
alternative paths (the low-rank form, the null basis as a chain): the engine
as built against itself with one path switched off."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np


def humanoid_ab(root: Path, switch_off: Callable[[object], None], seed: int):
    """tasks/humanoid.yaml from the half-sitting posture with its joints moved
    at random (0.1 and 0.3 rad, inside their limits; 40 states each) and random
    hand targets, stepped cold on two stacks: ``a`` as built, ``b`` after
    ``switch_off(b._native._eng)``.  Returns ``(a, b, diffs, backend, n)``:
    the largest command difference (rad/s) of each state where neither engine
    ran proxsuite or skipped a level, how many states ran proxsuite in each,
    and the states stepped."""
    from wbc.stack import load_stack

    path = root / "tasks" / "humanoid.yaml"
    a, b = load_stack(path), load_stack(path)
    assert a.engine == "native"
    switch_off(b._native._eng)
    for s in (a, b):
        s.solver.diagnostics = True
    rng = np.random.default_rng(seed)
    robot = a.robot
    q0 = robot.neutral()
    lo, hi = robot.limits.q_min[6:] + 1e-3, robot.limits.q_max[6:] - 1e-3   # (the joints')
    diffs, backend, n = [], [0, 0], 0
    for scale in (0.1, 0.3):
        for _ in range(40):
            q = q0.copy()
            q[7:] = np.clip(q0[7:] + rng.normal(0.0, scale, len(q0) - 7), lo, hi)
            t = rng.normal(0.0, 0.3, 3) + [0.3, -0.3, 0.9]
            for s in (a, b):
                s.task("hand").set_target(t)
            a._native.reset()
            b._native.reset()
            ca, cb = a.step(q), b.step(q)
            n += 1
            assert np.all(np.isfinite(ca.q_dot))
            its = [list(s.solver.info.iterations) for s in (a, b)]
            for i, it in enumerate(its):
                backend[i] += any(it)
            if any(its[0]) or any(its[1]) or a._native.skipped or b._native.skipped:
                continue
            diffs.append(float(np.max(np.abs(ca.q_dot - cb.q_dot))))
    return a, b, diffs, backend, n
