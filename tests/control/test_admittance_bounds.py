"""The admittance's bounds keep no wind-up (issue 21's survivors 2 and 3).

(A14) integrated with bounds on the offset and on its rate: at a bound the
velocity state is clipped with it (no stored velocity pushing outwards) and the
force-error integral of ``K_i`` is frozen, so the controller answers a reversed
error at once.
"""

from __future__ import annotations

import numpy as np
import pytest

from wbc.control import AdmittanceController, AdmittanceGains

F_D = np.array([0.0, 0.0, 20.0])
DT = 0.01


def _hold_force(c: AdmittanceController, t: float, force: float, seq: int) -> None:
    """A fresh filtered sample of ``force`` (N) on the squeeze axis at ``t``."""
    c.observe(t, seq, [0.0, 0.0, force])
    c.force[:] = [0.0, 0.0, force]


def test_a_mild_reversal_leaves_the_offset_bound_on_the_next_tick():
    """Backed off onto ``-max_offset`` by far too much force, then 1 N too little
    (19 N against 20 N): the arm starts closing in on the very next tick."""
    c = AdmittanceController(max_offset=0.01)
    _hold_force(c, 0.0, 200.0, 0)
    t = 0.0
    for k in range(100):
        t = k * DT
        c._t_sample = t
        c.step(t, DT, F_D)
    assert c.saturated[2] and c.offset[2] == pytest.approx(-0.01)
    assert c.velocity[2] == 0.0                    # no stored velocity at the bound
    _hold_force(c, t + DT, 19.0, 1)
    c.step(t + DT, DT, F_D)
    assert c.offset[2] > -0.01 and not c.saturated[2]
    assert c.rate[2] > 0.0


def test_the_integral_is_frozen_while_the_rate_is_at_its_bound():
    """``K_i = 3`` and a 10 N standing error: the offset's rate is clipped at
    ``max_rate`` (the offset far from its own bound) and the integral stops where
    the clipping began instead of winding up to ``integral_limit``."""
    g = AdmittanceGains(K_i=[0.0, 0.0, 3.0])
    c = AdmittanceController(g, max_offset=1.0, max_rate=0.05)
    _hold_force(c, 0.0, 10.0, 0)
    held = None
    for k in range(100):
        c._t_sample = k * DT
        c.step(k * DT, DT, F_D)
        clipped = abs(c.rate[2]) == pytest.approx(c.max_rate)
        if clipped and held is None:
            held = c.integral.copy()
        if held is not None:
            assert clipped
    assert held is not None and abs(c.offset[2]) < c.max_offset
    np.testing.assert_array_equal(c.integral, held)
    assert abs(c.integral[2]) < 0.2 * g.integral_limit
