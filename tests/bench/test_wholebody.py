"""The whole-body case of ``wbc bench tick`` (wbc/bench/wholebody.py): a few dozen
ticks of wbc (both stacks), placo and pink on the humanoid.  Every solver runs,
keeps the feet put, follows the hand's target, and all solve the same problem:
the first tick's errors and step agree with placo's.  No timing is asserted."""

from __future__ import annotations

import json

import numpy as np
import pytest

from wbc.bench import wholebody

N = 40      # ticks: 0.4 s, the hand's target 6 cm along its circle


@pytest.fixture(scope="module")
def runs() -> dict[str, dict]:
    return {"wbc": wholebody.run_wbc(N, 0),
            "wbc_weighted": wholebody.run_wbc(N, 0, weighted=True),
            "placo": wholebody.run_placo(N, 0),
            "pink": wholebody.run_pink(N, 0)}


@pytest.mark.parametrize("name", ["wbc", "wbc_weighted", "placo", "pink"])
def test_every_solver_keeps_the_feet_and_follows_the_hand(runs, name):
    r = runs[name]
    E = r["errors"]
    assert E.shape == (N, 17) and np.isfinite(E).all()
    assert np.isfinite(r["median_us"]) and r["p99_us"] >= r["median_us"] > 0
    # the feet: 5 µm / 26 µrad after the first tick's 6 mm CoM shift (second order),
    # then held
    assert r["max_feet_drift_m"] < 2e-5 and r["max_feet_drift_rad"] < 1e-4
    # joint limits: pink (daqp) leaves the grippers 1-2e-6 rad beyond their upper limit 0
    assert r["max_limit_violation_rad"] < (1e-5 if name == "pink" else 1e-9)
    feet_late = np.abs(E[N // 2:, :12]).max()
    assert feet_late < 1e-6
    # the hand: within 0.1 mm of a target that moved 6 cm; the CoM over the feet
    pb = wholebody.problem(N)
    assert np.linalg.norm(pb.hand[-1] - pb.hand[0]) > 0.05
    assert np.linalg.norm(E[-1, 14:17]) < 1e-4
    assert np.linalg.norm(E[-1, 12:14]) < 1e-5
    assert np.linalg.norm(E[0, 12:14]) < 1e-4         # dead-beat: there after one tick


def test_all_solve_the_same_problem(runs):
    ref = runs["placo"]
    step = np.abs(ref["first_dq"]).max()
    assert step > 1e-3                                  # the first tick moves the body
    # measured: wbc 3e-7 / 3e-8, wbc_weighted 6e-6 / 2e-8, pink (daqp) 1.5e-5 / 1.4e-5
    for name, tol_dq, tol_e in (("wbc", 2e-5, 1e-7), ("wbc_weighted", 2e-5, 1e-7),
                                ("pink", 1e-4, 3e-5)):
        r = runs[name]
        np.testing.assert_allclose(r["first_dq"], ref["first_dq"], atol=tol_dq, err_msg=name)
        np.testing.assert_allclose(r["first_errors"], ref["first_errors"], atol=tol_e,
                                   err_msg=name)


def test_native_runs_the_case_or_says_why():
    why = wholebody.native_refusal()
    if why is not None:
        assert "native" in why      # the case then runs (and reports) the Python engine
        return
    nat = wholebody.run_wbc(3, 0, engine="native")
    py = wholebody.run_wbc(3, 0, engine="python")
    np.testing.assert_allclose(nat["q_final"], py["q_final"], atol=1e-9)


def test_the_table_and_its_json(capsys):
    out = wholebody.run(ticks=(8, 2))
    table = capsys.readouterr().out
    json.dumps(out)
    for key in ("wbc_wholebody", "wbc_wholebody_weighted", "placo_wholebody", "pink_wholebody"):
        assert key in table and out[key]["median_us"] > 0
        assert out[key]["over_placo"]["wall"] == pytest.approx(
            out[key]["median_us"] / out["placo_wholebody"]["median_us"])
    assert out["wbc_wholebody"]["engine"] == ("python" if out["native_refused"] else "native")
    if out["native_refused"]:
        assert "native not yet: " + out["native_refused"] in table
