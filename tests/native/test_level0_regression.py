"""The native tick on the level-0 state of issue 21 (tests/qp/test_free_directions.py)."""

from __future__ import annotations

import numpy as np

from tests.conftest import ROOT
from tests.qp.test_free_directions import daqp_level0, level0_state


def test_the_native_tick_solves_the_level_whose_bound_moves_the_free_direction():
    from wbc.stack import load_stack

    py, nat = (load_stack(ROOT / "tasks" / "avoid.yaml") for _ in range(2))
    nat.use_engine("native")
    q = level0_state(py)
    level0_state(nat)
    ref, lb, ub = daqp_level0(py, q)
    for _ in range(3):
        a, b = py.step(q, []), nat.step(q, [])
        assert a.ok and b.ok, (a.message, b.message)
        np.testing.assert_allclose(b.q_dot, a.q_dot, atol=1e-9)
        py.robot.update(q)
        A, _ = py.pose.compute_rows(py.robot)
        np.testing.assert_allclose(A @ b.q_dot, A @ ref, atol=1e-6)
