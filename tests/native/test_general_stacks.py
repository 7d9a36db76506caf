"""Stacks beyond the two shipped ones: three levels, other ``min_norm`` modes,
a level with only the posture task, another regularisation: native equals
Python (both cold every tick)."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.native.testing import pairs_for, random_case, tick_both, twins

THREE = """
robot: ROBOT
levels:
  - tasks:
      - type: posture
        joints: [right_s0, right_w2]
        gain: 3.0
  - tasks:
      - type: repulsion
        weight: 1 - beta
  - tasks:
      - type: posture
        weight: beta
      - type: posture
        weight: 0.01
        joints: [right_e0, right_w0]
constraints:
  - type: joint_velocity
    scale: 0.5
  - type: joint_position
    margin: 0.05
solver:
  min_norm: {min_norm}
  regularization: {eps}
"""


@pytest.mark.parametrize("min_norm", ["auto", "always", "never"])
@pytest.mark.parametrize("eps", ["1.0e-10", "1.0e-6"])
def test_three_levels(stack_yaml, min_norm, eps):
    a, b = twins(stack_yaml(THREE.format(min_norm=min_norm, eps=eps)))
    rng = np.random.default_rng([len(min_norm), len(eps), int(eps[-1])])
    worst = 0.0
    for _ in range(80):
        case = random_case(rng, a, outside=0.01, n_points=3, spread=0.2)
        pairs = pairs_for(a, case, max_distance=0.3)
        ca, cb = tick_both(a, b, case, pairs, cold=True)
        assert ca.ok == cb.ok and ca.beta == cb.beta and ca.warnings == cb.warnings
        worst = max(worst, float(np.max(np.abs(ca.q_dot - cb.q_dot))))
    # ε = 1e-10 leaves curvature 1e-10 in directions no level fixes well: rounding
    # is amplified there (as in test_avoid_equivalence); ε = 1e-6 does not
    assert worst < (1e-6 if eps == "1.0e-10" else 1e-8), worst


def test_pose_only(stack_yaml):
    text = """
robot: ROBOT
levels:
  - tasks:
      - type: pose
        gain: [4, 4, 4, 2, 2, 2]
"""
    a, b = twins(stack_yaml(text))
    rng = np.random.default_rng(41)
    oks = 0
    for _ in range(50):
        case = random_case(rng, a, outside=-0.1)
        ca, cb = tick_both(a, b, case, [], cold=True)
        # no limits, one level of 6 rows: proxsuite on J^T J + 1e-10 I often runs
        # out of iterations (the reference holds then); both engines alike
        assert ca.ok == cb.ok
        oks += ca.ok
        if ca.ok:
            assert np.max(np.abs(ca.q_dot - cb.q_dot)) < 1e-6
    assert oks > 0
