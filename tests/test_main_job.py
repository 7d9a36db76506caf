"""The main job (`wbc run`, the README's first command) and the kinematic demo."""

from __future__ import annotations

import json

import numpy as np


def test_main_job_teaches_learns_generalises_and_carries(tmp_path, capsys):
    from wbc.demo import run_demo

    out = tmp_path / "run"
    assert run_demo(out, progress=False) == 0
    text = capsys.readouterr().out
    for words in ("force error", "EE deviation", "closest robot-obstacle distance",
                  "box dropped / crushed"):
        assert words in text
    m = json.loads((out / "metrics.json").read_text())
    assert not m["dropped"] and not m["crushed"]
    assert m["qp_failures"] == 0 and m["joint_limit_violations"] == 0
    assert m["collisions"] == 0
    assert np.isfinite(m["force_err_rms_N"]) and m["force_err_rms_N"] < 5.0
    # the learned model and the taught demonstrations are kept
    assert (out / "carry_stage.json").is_file()
    assert len(list((out / "demos").glob("demo_*.csv"))) == 4
    for f in ("force.png", "joints.png"):
        assert (out / f).stat().st_size > 0
    # generalisation: the heavier box asked for a larger force goal
    import re

    line = next(s for s in text.splitlines() if "force goal" in s)
    learned, generalised = (float(x) for x in re.findall(r"(\d+\.\d+)", line)[-2:])
    assert generalised > learned * 1.2


def test_kinematic_demo_of_the_core(tmp_path, capsys):
    from wbc.demo import run_kinematic_demo

    out = tmp_path / "kin"
    assert run_kinematic_demo(duration=8.0, out=str(out), progress=False) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["qp_failures"] == 0
    assert m["joint_limit_violations"] == 0 and m["velocity_limit_violations"] == 0
    assert m["ee_dev_max_m"] < 5e-3          # the hand keeps its path
    assert m["beta_min"] < 0.5               # the obstacle did come near
    assert m["posture_gap_max_rad"] > 0.05   # and the posture gave way
