"""3-D repulsion rows (A19), the scalar fallback (A21), forced modes and the
``links`` filter: native equals Python.

The paper's stack leaves one direction to level 2 (scalar rows only); the 3-D
form needs three or more free directions, so this stack puts a posture task on
three joints above: level 2 keeps four directions, gets 3-D rows wherever
``J_o Z`` has rank 3, and is solved by proxsuite (rows ``lb <= x + Z z <= ub``)
and then the minimum-norm stage.  Both engines start cold each tick.
"""

from __future__ import annotations

import numpy as np
import pytest

from wbc.native.testing import HELD_ARM_REPULSION, pairs_for, random_case, tick_both, twins

STACK = HELD_ARM_REPULSION + """        mode: {mode}
        {links}
      - type: posture
        weight: beta
constraints:
  - type: joint_position
  - type: joint_velocity
"""

AVOID_FORCED = """
robot: ROBOT
levels:
  - tasks:
      - type: pose
  - tasks:
      - type: repulsion
        weight: 1 - beta
        mode: {mode}
      - type: posture
        weight: beta
constraints:
  - type: joint_position
  - type: joint_velocity
"""


def run(a, b, rng, n=150, outside=-0.1, n_points=3):
    """The rows' forms seen and the worst difference, apart from at most 2 % of
    the ticks, which may differ up to 1e-6 (docs/core.md: where proxsuite
    iterates, rounding of its input moves its answer; with the near-singular
    damping, the free directions' curvature λ_max² makes that visible on ~1
    tick in 150)."""
    rows, diffs = set(), []
    for _ in range(n):
        case = random_case(rng, a, outside=outside, n_points=n_points, spread=0.2)
        pairs = pairs_for(a, case, max_distance=0.3)
        ca, cb = tick_both(a, b, case, pairs, cold=True)
        assert ca.ok == cb.ok and ca.beta == cb.beta
        assert np.all(np.isfinite(cb.q_dot))
        rows |= {r for _, _, r in a.repulsion.last}
        diffs.append(float(np.max(np.abs(ca.q_dot - cb.q_dot))))
    d = np.sort(diffs)
    assert d[-1] < 1e-6, d[-1]
    return rows, float(d[int(0.98 * len(d)) - 1])


def test_auto_gives_3d_and_scalar_rows(stack_yaml):
    a, b = twins(stack_yaml(STACK.format(mode="auto", links="")))
    rows, worst = run(a, b, np.random.default_rng(11))
    assert rows == {1, 3}, rows          # both forms occurred
    assert worst < 1e-8, worst


@pytest.mark.parametrize("mode,expect", [("3d", {3}), ("scalar", {1})])
def test_forced_modes(stack_yaml, mode, expect):
    a, b = twins(stack_yaml(STACK.format(mode=mode, links="")))
    rows, worst = run(a, b, np.random.default_rng(12))
    assert rows == expect
    assert worst < 1e-8, worst


@pytest.mark.parametrize("mode", ["3d", "scalar"])
def test_forced_modes_under_the_pose_task(stack_yaml, mode):
    a, b = twins(stack_yaml(AVOID_FORCED.format(mode=mode)))
    rows, worst = run(a, b, np.random.default_rng(13), outside=-0.15)
    assert rows == ({3} if mode == "3d" else {1})
    assert worst < 1e-6, worst   # EE-rigid links: see wbc.native.testing.EE_RIGID


def test_links_filter(stack_yaml):
    text = STACK.format(mode="auto",
                        links="links: [right_lower_elbow, right_upper_forearm]")
    a, b = twins(stack_yaml(text))
    rng = np.random.default_rng(14)
    seen = set()
    for _ in range(100):
        case = random_case(rng, a, outside=-0.1, n_points=4, spread=0.2)
        pairs = pairs_for(a, case, max_distance=0.3)
        ca, cb = tick_both(a, b, case, pairs, cold=True)
        seen |= {p.link for p, _, _ in a.repulsion.last}
        assert np.max(np.abs(ca.q_dot - cb.q_dot)) < 1e-8
    assert seen == {"right_lower_elbow", "right_upper_forearm"}
