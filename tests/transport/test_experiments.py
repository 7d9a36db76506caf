"""The experiments and their metrics (wbc.transport.experiments)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tests.conftest import ROOT
from wbc.transport.experiments import (
    CarryRun,
    _worst,
    contact_dropouts,
    force_samples,
    interference_metrics,
    metrics,
    run_experiment,
)


def _run(f_raw=None, interference=(), offset_n=None, pad=None, events=()):
    """A synthetic 100 Hz run of 4 s: cue at 1 s, carry until 3.5 s, F/T at 50 Hz."""
    from wbc.world.events import Event

    t = np.round(np.arange(0, 4.0, 0.01), 10)
    n = t.size
    f_t = np.floor(t / 0.02 + 1e-9) * 0.02            # the latest 50 Hz sample
    f_d = np.full(n, 10.0)
    if f_raw is None:
        f_raw = f_d + 0.5 * np.sin(2 * np.pi * f_t)   # held between samples, like the sensor
    off_n = np.zeros(n) if offset_n is None else offset_n
    log = {"t": t, "f_t": f_t, "f_raw": f_raw, "f_d": f_d, "f_meas": f_raw,
           "ee": np.zeros((n, 3)), "x_d": np.zeros((n, 3)), "offset": np.zeros((n, 3)),
           "offset_n": off_n, "q": np.zeros((n, 7)), "ok": np.ones(n, bool),
           "beta": np.ones(n), "min_dist": np.full(n, np.inf)}
    log["ee"][:, 0] = 0.002                            # a 2 mm deviation
    th = np.round(np.arange(0, 4.0, 0.02), 10)
    hist = {"t": th, "pad_force": np.full(th.size, 10.0) if pad is None else pad,
            "min_distance": np.full(th.size, np.inf),
            "intended_force": 10.0 + np.interp(th, t, -off_n * 1e3)}
    return CarryRun(seed=1, log=log, history=hist, events=[Event(*e) for e in events],
                    t_cue=1.0, t_end=3.5, joint_limits=(np.full(7, -1.0), np.full(7, 1.0)),
                    L_min=0.1, interference=interference)


def test_force_error_is_on_each_sensor_sample_once_during_the_carry():
    r = _run()
    t_s, f_s, f_d = force_samples(r)
    np.testing.assert_allclose(np.diff(t_s), 0.02, atol=1e-9)    # each sample once
    m = metrics(r)
    inside = (t_s >= 1.0) & (t_s <= 3.5)
    err = f_s[inside] - f_d[inside]
    assert m["force_err_max_N"] == pytest.approx(np.max(np.abs(err)))
    assert m["force_err_rms_N"] == pytest.approx(np.sqrt(np.mean(err ** 2)))
    assert m["ee_dev_max_m"] == pytest.approx(0.002)
    assert not m["dropped"] and m["collisions"] == 0 and m["contact_dropouts"] == 0


def test_the_grasp_before_the_cue_is_reported_apart():
    f = np.full(400, 10.0)
    f[50:80] = 30.0                                    # a grasp transient at 0.5-0.8 s
    m = metrics(_run(f_raw=f))
    assert m["force_err_max_N"] == pytest.approx(0.0)
    assert m["grasp_force_err_max_N"] == pytest.approx(20.0)


def test_a_contact_dropout_is_counted_and_kept_in_the_max():
    f = np.full(400, 10.0)
    f[200:202] = 0.1                                   # the sample at t = 2.00 s reads ~0
    pad = np.full(200, 10.0)
    pad[100] = 0.0                                     # the world's contact vanished there
    r = _run(f_raw=f, pad=pad)
    t_s, _, _ = force_samples(r)
    assert np.flatnonzero(contact_dropouts(r, t_s)).tolist() == [100]
    m = metrics(r)
    assert m["contact_dropouts"] == 1
    assert m["force_err_max_N"] == pytest.approx(9.9)
    assert m["force_err_max_no_dropout_N"] == pytest.approx(0.0)


def test_yielding_to_a_push_correlates_positively():
    t = np.arange(0, 4.0, 0.01)
    push = np.where((t > 1.5) & (t < 2.5), 5.0, 0.0)
    r = _run(interference=((1.5, 5.0, 0.1, 0.8),), offset_n=-push * 1e-3)   # backs off 5 mm
    out = interference_metrics(r)
    assert out["push_yield_correlation"] > 0.99
    assert out["press_1_response_mm"] == pytest.approx(5.0)


def test_worst_case_over_partners():
    per = {"a": {"force_err_max_N": 1.0, "min_obstacle_dist_m": 0.2, "dropped": False,
                 "lift_off_s": math.nan, "collisions": 0},
           "b": {"force_err_max_N": 2.0, "min_obstacle_dist_m": 0.1, "dropped": True,
                 "lift_off_s": 1.5, "collisions": 2}}
    w = _worst(per)
    assert w == {"force_err_max_N": 2.0, "min_obstacle_dist_m": 0.1, "dropped": True,
                 "lift_off_s": 1.5, "collisions": 2}


@pytest.mark.parametrize("name", ["force-control", "interference"])
def test_experiment_writes_metrics_and_figures(tmp_path, name):
    hooked = []
    res = run_experiment(name, tmp_path, seed=1, hook=lambda ctrl, world: hooked.append(ctrl))
    assert len(hooked) == 5                  # the hook sees the 4 demonstrations and the carry
    saved = json.loads((tmp_path / "metrics.json").read_text())
    p = saved["per_partner"]["partner_1"]
    for k in ("force_err_max_N", "force_err_rms_N", "ee_dev_max_m", "min_obstacle_dist_m",
              "dropped", "crushed", "joint_limit_violations", "qp_failures"):
        assert k in p
    assert not p["dropped"] and not p["crushed"] and p["qp_failures"] == 0
    assert p["joint_limit_violations"] == 0
    assert p["carried_force_err_max_N"] < 3.0          # the carry itself is well regulated
    # the partner's own pace, held back by the robot (docs/world.md): in [0, 1], the time
    # lost what the pace gave up, at most the carry's length
    assert 0.0 <= p["partner_pace_min"] <= 1.0 and 0.0 <= p["partner_held_s"] < 10.0
    assert (p["partner_held_s"] > 0.0) == (p["partner_pace_min"] < 1.0)
    for f in res["figures"]:
        assert (tmp_path / f.split("/")[-1]).exists()
    if name == "interference":
        assert p["push_yield_correlation"] > 0.5       # Fig. C1c: yields, then closes in
        assert p["press_1_response_mm"] > 5.0 and p["ease_2_response_mm"] > 5.0


def test_partner_2_carry_has_no_contact_dropout_and_a_bounded_lift_off():
    """Partner 2 is the one whose carry had the pad-box contact vanish for a
    physics step at 2.4 s (the F/T read ~0 N, and the partner felt a slip), and
    whose lift-off left 4.4 N: with the compliant pad and palms, the damped
    stand and the palms' slip sense, neither happens (docs/transport.md)."""
    import mujoco

    from wbc.transport.experiments import _scenario, carry, learn_from_teaching

    sc = _scenario(None)
    stage, _ = learn_from_teaching(sc)
    seen = {}
    pad = []
    orig = mujoco.mj_step

    def step(m, d, n=1):                     # the pad-box force at every physics step
        for _ in range(n):
            orig(m, d)
            w = seen.get("world")
            if w is not None:
                a = w.contacts.a_pad
                pad.append((d.time, float(np.linalg.norm(d.sensordata[a + 1:a + 4]))))

    mujoco.mj_step = step
    try:
        run = carry(sc, stage, seed=2, force_control=True, obstacles=False,
                    hook=lambda ctrl, world: seen.update(world=world))
    finally:
        mujoco.mj_step = orig
    m = metrics(run)
    t, f = np.array(pad).T
    held = (t > run.t_cue) & (t < run.t_end)
    assert f[held].min() > 5.0               # never let go, not even for one step
    assert m["contact_dropouts"] == 0 and not m["dropped"] and m["slips"] == 0
    assert seen["world"].partner.slips_felt == 0
    assert m["force_err_max_N"] < 2.5        # the lift-off, the worst of the carry
    assert m["carried_force_err_max_N"] < 1.2


def test_the_carry_runs_its_own_stack_and_perception_sees_as_far():
    """The carries use tasks/carry.yaml (the paper's stack with the carry's
    repulsion and a joint acceleration limit); the perception reports pairs from
    beyond its L_max, so that β never jumps when an obstacle comes into view."""
    from wbc.limits import JointAccelerationLimit
    from wbc.stack import load_stack
    from wbc.transport.experiments import CARRY_STACK, perception_config

    stack = load_stack(CARRY_STACK)
    assert any(isinstance(lim, JointAccelerationLimit) for lim in stack.limits)
    L_max = stack.repulsion.L_max
    assert L_max > 0.3 and stack.repulsion.L_min == pytest.approx(0.1)
    cfg = perception_config(stack)
    assert cfg.distance.max_distance >= L_max + 0.1 - 1e-12
    assert cfg.roi.max_distance >= cfg.distance.max_distance
    paper = load_stack(ROOT / "tasks" / "avoid.yaml")     # the paper's: unchanged reach
    assert perception_config(paper).distance.max_distance == pytest.approx(0.4)


def test_obstacle_partner_2_meets_the_targets(tmp_path):
    """Fig. C4b with partner 2 (the largest EE deviation of the four): the
    forearm is avoided beyond L_min with the squeeze and the EE path kept."""
    res = run_experiment("obstacle", tmp_path, seed=2)
    p = res["per_partner"]["partner_2"]
    assert p["min_obstacle_dist_m"] > 0.1 and p["collisions"] == 0
    assert p["obstacle_box_contacts"] == 0       # the forearm comes at the arm, not the box
    assert p["force_err_max_N"] <= 2.5
    assert p["ee_dev_max_m"] <= 0.005
    assert p["qp_failures"] == 0 and p["joint_limit_violations"] == 0
    assert not p["dropped"] and not p["crushed"]


def test_generalize_partner_2_meets_the_target(tmp_path):
    """Fig. C4a with partner 2 (the largest error of the four): the 2 kg box
    leaves its stand and is carried to the new goal with the squeeze within
    1.5 N of the generalised force DMP's once carried, and within the paper's
    3 N (after generalisation, on a real Baxter) through the lift-off.  (The
    lift-off's vertical compliance, on by default since it takes generalize's
    worst over partners 1-64 from 13.5 to 2.7 N, costs this partner its
    lift-off: 1.0 -> 2.2 N; docs/transport.md, "Over 64 partners".)"""
    res = run_experiment("generalize", tmp_path, seed=2)
    p = res["per_partner"]["partner_2"]
    assert p["carried_force_err_max_N"] <= 1.5
    assert p["force_err_max_N"] <= 3.0
    assert not p["dropped"] and not p["crushed"] and p["slips"] == 0
    assert p["qp_failures"] == 0 and p["joint_limit_violations"] == 0


def test_the_median_over_partners_and_the_share_of_events():
    from wbc.transport.experiments import _median

    per = {f"p{i}": {"force_err_max_N": e, "dropped": d, "partner_slip_reflexes": r,
                     "lift_off_s": lo}
           for i, (e, d, r, lo) in enumerate([(1.0, False, 0, 1.8), (5.0, True, 2, math.nan),
                                               (2.0, False, 1, 1.9)])}
    m = _median(per)
    assert m == {"force_err_max_N": 2.0, "dropped": pytest.approx(1 / 3),
                 "partner_slip_reflexes": 1.0, "lift_off_s": pytest.approx(1.85)}
    assert _worst(per)["partner_slip_reflexes"] == 2


def test_the_partner_reflexes_are_counted_from_the_world():
    r = _run()
    assert metrics(r)["partner_slip_reflexes"] == 0
    r.felt_slips = (1.7, 2.4)
    assert metrics(r)["partner_slip_reflexes"] == 2


def test_one_seed_or_a_non_empty_partner_list_not_both(tmp_path):
    from wbc.errors import WbcError

    with pytest.raises(WbcError, match="not both"):
        run_experiment("force-control", tmp_path, seed=1, partners=[1, 2])
    with pytest.raises(WbcError, match="empty list"):
        run_experiment("force-control", tmp_path, partners=[])


def test_the_force_figure_marks_the_lift_off_and_the_partner_reflexes(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    import wbc.transport.figures as F

    r = _run(events=((1.8, "lift"),))
    r.felt_slips = (1.6,)
    drawn: list[Figure] = []
    save = F.save_figure
    monkeypatch.setattr(F, "save_figure",
                        lambda fig, path, **kw: (drawn.append(fig), save(fig, path, **kw))[1])
    path = F.force_figure("generalize", [r], tmp_path, band=1.5)
    assert path.is_file()
    ax = drawn[0].axes[0]
    labels = ax.get_legend_handles_labels()[1]
    assert "lift-off (world)" in labels and "partner felt a slip (reflex)" in labels
    tri = next(ln for ln in ax.get_lines() if ln.get_label() == "partner felt a slip (reflex)")
    assert list(tri.get_xdata()) == [1.6]


# ------------------------------------------------------------------ results are safe
def _fake_partners(monkeypatch, tmp_path, stop_at=None, dropped=()):
    """run_experiment without the world: teaching and carries replaced by
    stand-ins; ``seen[k]`` is what metrics.json held when partner k+1 started."""
    from types import SimpleNamespace

    import wbc.transport.experiments as E
    import wbc.transport.figures as F

    seen: list[list[int]] = []
    monkeypatch.setattr(E, "learn_from_teaching", lambda sc, out=None, hook=None: (None, []))
    monkeypatch.setattr(F, "experiment_figures", lambda *a: [])

    def partner_run(name, sc, stage, seed, perception=False, hook=None, separation=False,
                    lift=None):
        f = tmp_path / "metrics.json"
        seen.append(json.loads(f.read_text())["partners"] if f.exists() else [])
        if seed == stop_at:
            raise KeyboardInterrupt
        run = SimpleNamespace(seed=seed, log={"t": np.zeros(2)})
        return run, {"force_err_max_N": float(seed), "dropped": seed in dropped,
                     "crushed": False}

    monkeypatch.setattr(E, "partner_run", partner_run)
    return seen


def test_each_partner_is_kept_as_it_finishes_and_an_interrupt_says_so(tmp_path, monkeypatch):
    from wbc.transport.experiments import RunInterrupted

    seen = _fake_partners(monkeypatch, tmp_path, stop_at=18)
    with pytest.raises(RunInterrupted, match="17 of 1000 partner"):
        run_experiment("force-control", tmp_path, partners=list(range(1, 1001)))
    assert seen == [list(range(1, k)) for k in range(1, 19)]   # written after each partner
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["partners"] == list(range(1, 18)) and len(m["partners_planned"]) == 1000
    assert m["complete"] is False and m["interrupted"] is True
    assert m["worst"]["force_err_max_N"] == 17.0 and m["median"]["force_err_max_N"] == 9.0
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temp


def test_the_command_line_keeps_the_finished_partners_and_exits_130(tmp_path, monkeypatch,
                                                                       capsys):
    from wbc.cli import EXIT_INTERRUPTED, main

    _fake_partners(monkeypatch, tmp_path, stop_at=18)
    assert main(["experiment", "force-control", "--out", str(tmp_path), "--partners",
                 "1-1000"]) == EXIT_INTERRUPTED
    err = capsys.readouterr().err
    assert "interrupted: 17 of 1000 partner(s) finished, kept in" in err
    assert "complete: false" in err
    assert not (tmp_path / ".wbc.lock").exists()


def test_a_dropped_box_exits_1_and_a_folder_with_results_needs_force(tmp_path, monkeypatch,
                                                                        capsys):
    from wbc.cli import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, main

    _fake_partners(monkeypatch, tmp_path, dropped=(2,))
    argv = ["experiment", "force-control", "--out", str(tmp_path), "--partners", "1-3"]
    assert main(argv) == EXIT_FAILED
    assert "target failed: the box was dropped" in capsys.readouterr().err
    assert main(argv) == EXIT_BAD_INPUT                     # another run's results
    err = capsys.readouterr().err
    assert "holds the results of another run" in err and "metrics.json" in err
    assert main([*argv, "--force"]) == EXIT_FAILED
    _fake_partners(monkeypatch, tmp_path)                   # nothing dropped: success
    assert main([*argv, "--force"]) == EXIT_OK
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["complete"] is True and m["partners"] == [1, 2, 3]


def test_a_negative_partner_seed_is_refused(tmp_path):
    from wbc.errors import WbcError

    with pytest.raises(WbcError, match=r"partner seed must be an integer >= 0 \(got -3\)"):
        run_experiment("force-control", tmp_path, seed=-3)
