"""The kinematic demo of the core (``run_kinematic_demo``) as a replay, from its log."""

from __future__ import annotations

import numpy as np

from wbc.viz.kinematic import demo_run, play
from wbc.viz.record import Recorder


def test_the_kinematic_demo_log_replays(drawing, tmp_path):
    from wbc.demo import run_kinematic_demo

    out = tmp_path / "kin"
    assert run_kinematic_demo(duration=6.0, out=str(out), progress=False) == 0
    info, snaps = demo_run(out / "log.npz", fps=10)
    assert info.kind == "kinematic" and len(snaps) == 60
    assert min(s.beta for s in snaps) < 0.5                       # the obstacle came
    near = min(snaps, key=lambda s: s.min_distance)
    assert 4.0 <= near.t <= 6.0 and near.min_distance < 0.3
    assert np.allclose(snaps[0].x_d, np.load(out / "log.npz")["ee_ref"][0])
    rec = Recorder(drawing)
    play(info, snaps, [rec])
    page = rec.save(tmp_path / "kin.html").read_text()
    assert "kinematic demo of the core" in page
