"""The model handed to C++ (``pin.Model.saveToString`` -> ``loadFromString``)
is the Python model: same frame placements at random configurations."""

from __future__ import annotations

import numpy as np

from wbc.native.testing import twins


def test_frame_poses_equal(root):
    a, b = twins(root / "tasks" / "avoid.yaml")
    eng = b._native._eng
    robot = a.robot
    model = robot.model
    assert eng.nv == model.nv
    rng = np.random.default_rng(31)
    for _ in range(20):
        q = robot.limits.q_min + (robot.limits.q_max - robot.limits.q_min) * rng.uniform(
            size=model.nv)
        robot.update(q)
        for fid in range(model.nframes):
            np.testing.assert_allclose(eng.frame_pose(q, fid),
                                       robot.data.oMf[fid].homogeneous, atol=1e-12, rtol=0)
