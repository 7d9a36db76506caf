"""The qpsolvers backends (osqp, daqp, proxqp, ...) under the native engine:
the rows are built in C++, each level's QP is solved by the stack's own backend
through a Python callback, so the command is the Python engine's (both cold:
the backends warm-start from their previous solution per level)."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers

from wbc.errors import NoSolutionFound
from wbc.native.testing import (
    ARM_POSE_LEVEL,
    BOX_LIMITS,
    HELD_ARM_REPULSION,
    pairs_for,
    random_case,
    tick_both,
    twins,
)

STACK = HELD_ARM_REPULSION + """      - type: posture
        weight: beta
""" + BOX_LIMITS + """  - type: collision_damper
solver:
  backend: {backend}
"""

ONE_LEVEL = ARM_POSE_LEVEL + BOX_LIMITS + """\
    scale: 0.01          # binds: the backend runs (not the unconstrained optimum)
solver:
  backend: daqp
"""

#: how close each backend's answers to the same QP are (iterative ones: their
#: tolerance), and how far outside their range the joints may start: osqp's
#: infeasibility detection on the states with joints beyond their limits, where
#: level 2 barely fits, flips with the rounding of its input (it skips level 2 in
#: one engine and not the other), so the iterative ones are compared inside the range
TOL = {"daqp": 1e-9, "proxqp": 1e-7, "osqp": 1e-7}
OUTSIDE = {"daqp": 0.01, "proxqp": -0.05, "osqp": -0.05}


@pytest.mark.parametrize("backend", sorted(set(qpsolvers.available_solvers) & set(TOL)))
def test_qpsolvers_backend_equal(stack_yaml, backend, monkeypatch):
    a, b = twins(stack_yaml(STACK.format(backend=backend)))
    assert b.engine == "native"
    calls = []
    solve = b.solver.backend.solve

    def counted(level, *args):
        calls.append(level)
        return solve(level, *args)

    monkeypatch.setattr(b.solver.backend, "solve", counted)
    rng = np.random.default_rng(len(backend))
    worst = 0.0
    for _ in range(40):
        case = random_case(rng, a, outside=OUTSIDE[backend], n_points=3, spread=0.2)
        pairs = pairs_for(a, case, max_distance=0.3)
        ca, cb = tick_both(a, b, case, pairs, cold=True)
        assert ca.ok == cb.ok and ca.beta == cb.beta and ca.warnings == cb.warnings
        worst = max(worst, float(np.max(np.abs(ca.q_dot - cb.q_dot))))
    assert worst < TOL[backend], worst
    assert set(calls) >= {0, 1}   # the first level's QP (limits bound) and the second's


def test_backend_failure_is_no_solution_found(stack_yaml, monkeypatch):
    """A backend that fails raises NoSolutionFound through the native tick, with
    the level and status, and the step holds position."""
    a, b = twins(stack_yaml(ONE_LEVEL))

    def fail(level, H, g, E, e, cons):
        raise NoSolutionFound(f"level {level}: daqp found no solution", level=level,
                              status="failed")

    rng = np.random.default_rng(3)
    case = random_case(rng, a, outside=0.0, target_step=0.2)
    for s in (a, b):
        monkeypatch.setattr(s.solver.backend, "solve", fail)
    errs = []
    for s in (a, b):
        with pytest.raises(NoSolutionFound) as e:
            s.solve(case.q)
        errs.append((e.value.level, e.value.status, str(e.value)))
    assert errs[0] == errs[1]
    ca, cb = a.step(case.q), b.step(case.q)
    assert not ca.ok and not cb.ok and ca.message == cb.message
    assert np.array_equal(ca.q_target, cb.q_target) and not np.any(cb.q_dot)
