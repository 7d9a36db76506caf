"""Faults injected into the world (wbc.config.faults, wbc.world.faults): the schema's
errors, and what each kind does to what the controller reads."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.conftest import ROOT


def _scenario(faults, **changes):
    from wbc.config.scenario import scenario_from_dict
    from wbc.world.scenario import load_scenario

    sc = load_scenario(ROOT / "scenarios" / "default.yaml")
    data = sc.model_dump(mode="json", exclude={"source"})
    data["camera"]["enabled"] = False
    data["obstacles"] = []
    data.update(changes)
    data["faults"] = faults
    return scenario_from_dict(data, source=sc.source)


@pytest.fixture()
def worlds():
    from wbc.world.world import World

    made = []

    def make(sc, **kw):
        w = World(sc, **kw)
        made.append(w)
        return w

    yield make
    for w in made:
        w.close()


# ------------------------------------------------------------------------ the schema
@pytest.mark.parametrize("fault, field, value", [
    ({"kind": "ft_spike", "start": 1.0, "size": float("nan")}, "faults[0].size", None),
    ({"kind": "ft_stale", "start": -1.0}, "faults[0].start", -1.0),
    ({"kind": "ft_stale", "start": 1.0, "duration": 0.0}, "faults[0].duration", 0.0),
    ({"kind": "ft_stale", "start": 1.0, "size": 3.0}, "faults[0].size", 3.0),
    ({"kind": "servo_lag", "start": 1.0, "joint": "right_s0", "time_constant": True},
     "faults[0].time_constant", True),
    ({"kind": "smoke", "start": 1.0}, "faults[0]", None),
])
def test_a_bad_fault_is_a_clear_error_naming_its_field(fault, field, value):
    from wbc.errors import ConfigError

    with pytest.raises(ConfigError) as e:
        _scenario([fault])
    assert e.value.field == field
    if value is not None:
        assert e.value.value == value


def test_a_fault_naming_a_missing_obstacle_or_joint_is_refused(worlds):
    from wbc.errors import ConfigError

    with pytest.raises(ConfigError) as e:
        _scenario([{"kind": "obstacle_appear", "start": 1.0, "obstacle": "ghost"}])
    assert e.value.field == "faults[0].obstacle" and e.value.value == "ghost"
    with pytest.raises(ConfigError) as e:
        worlds(_scenario([{"kind": "servo_stuck", "start": 1.0, "joint": "left_e0"}]))
    assert e.value.field == "faults[0].joint" and e.value.value == "left_e0"


def test_the_faults_list_is_usable_from_python_and_from_yaml(tmp_path):
    from wbc.config.faults import FTSpike
    from wbc.world.scenario import load_scenario

    text = (ROOT / "scenarios" / "default.yaml").read_text()
    text += "faults:\n  - {kind: ft_spike, start: 2.0, size: 30.0}\n" \
            "  - {kind: servo_stuck, start: 3.0, duration: 0.5, joint: right_e0}\n"
    p = tmp_path / "faulty.yaml"
    p.write_text(text.replace("../robots/", str(ROOT / "robots") + "/"))
    sc = load_scenario(p)
    assert isinstance(sc.faults[0], FTSpike) and sc.faults[0].duration == 0.02
    assert sc.faults[1].active(3.2) and not sc.faults[1].active(3.5)


# ------------------------------------------------------------------------ F/T faults
def _samples(world, t_end):
    """Every distinct F/T sample the robot offers, stepping at 100 Hz."""
    out = {}
    t = 0.0
    while t <= t_end + 1e-9:
        world.step_until(t)
        ws = world.robot.wrench()
        out.setdefault(ws.seq, ws)
        t += 0.01
    return out


def test_a_stale_sensor_resends_its_last_sample(worlds):
    w = worlds(_scenario([{"kind": "ft_stale", "start": 0.5, "duration": 0.3}]))
    seen = []
    for k in range(100):
        w.step_until(0.01 * k)
        seen.append((0.01 * k, w.robot.wrench()))
    during = [ws for t, ws in seen if 0.5 <= t < 0.8]
    assert len({ws.seq for ws in during}) == 1 and during[0].t < 0.5     # the one before
    after = [ws for t, ws in seen if t >= 0.8 - 1e-9]
    assert after[0].seq == during[0].seq + 1 and after[0].t >= 0.8 - 1e-9  # fresh again
    kinds = [(e.kind, e.detail["fault"]) for e in w.truth.events if "fault" in e.kind]
    assert kinds == [("fault", "ft_stale"), ("fault_end", "ft_stale")]


def test_a_spike_adds_its_size_to_the_squeeze_and_nan_is_a_new_nan_sample(worlds):
    clean = _samples(worlds(_scenario([])), 0.5)
    faulty = _samples(worlds(_scenario([
        {"kind": "ft_spike", "start": 0.2, "size": 40.0, "duration": 0.05},
        {"kind": "ft_nan", "start": 0.4}])), 0.5)
    assert sorted(clean) == sorted(faulty)              # the same samples, numbered alike
    for seq, ws in clean.items():
        f = faulty[seq]
        if 0.2 <= ws.t < 0.25:
            assert f.squeeze == pytest.approx(ws.squeeze + 40.0, abs=1e-9)
            np.testing.assert_array_equal(f.force[:2], ws.force[:2])
        elif 0.4 <= ws.t < 0.42:
            assert np.all(np.isnan(f.force)) and np.all(np.isnan(f.torque))
        else:
            np.testing.assert_array_equal(f.force, ws.force)
    assert sum(0.2 <= ws.t < 0.25 for ws in clean.values()) == 3


def test_a_camera_dropout_exposes_no_frame(worlds):
    sc = _scenario([{"kind": "camera_dropout", "start": 0.3, "duration": 0.4}])
    sc.camera.enabled = True
    w = worlds(sc)
    seqs = {}
    for k in range(100):
        w.step_until(0.01 * k)
        seqs[round(0.01 * k, 2)] = w.camera.seq        # exposures (none rendered)
    assert seqs[0.69] == seqs[0.31]                     # nothing new in the window
    assert seqs[0.3] - seqs[0.0] == 8 and seqs[0.99] - seqs[0.69] == 9   # 30 Hz outside it


# ------------------------------------------------------------------ partner, obstacle
def test_the_partner_lets_go_over_the_given_time(worlds):
    w = worlds(_scenario([{"kind": "partner_release", "start": 1.5, "over": 0.2}]))
    w.step_until(1.5)
    f0 = w.partner.intended_force
    assert f0 > 5.0
    w.step_until(1.6)                                   # half way: minimum jerk, 1/2
    assert w.partner.intended_force == pytest.approx(0.5 * f0, rel=0.25)
    w.step_until(1.8)
    assert w.partner.intended_force == 0.0
    w.step_until(2.5)
    assert w.partner.intended_force == 0.0 and w.truth.squeeze().hand < 0.5


def test_an_appearing_obstacle_exists_only_in_its_window(worlds):
    obstacle = {"name": "ball", "shape": "sphere", "size": [0.05],
                "path": [{"t": 0.0, "pos": [0.5, -0.9, 0.3]}]}
    w = worlds(_scenario([{"kind": "obstacle_appear", "start": 0.2, "duration": 0.3,
                           "obstacle": "ball"}], obstacles=[obstacle]))
    where = {}
    for t in (0.0, 0.1, 0.2, 0.4, 0.5, 0.7):
        w.step_until(t)
        where[t] = w.truth.obstacle_poses()["ball"][0].copy()
    for t in (0.0, 0.1, 0.5, 0.7):
        assert where[t][2] < -40.0                      # parked far below the floor
    for t in (0.2, 0.4):
        np.testing.assert_allclose(where[t], [0.5, -0.9, 0.3], atol=1e-12)


# ----------------------------------------------------------------------------- servo
def _commanded_step(w, joint, delta, t0, t_end):
    """Hold the arm, then command ``delta`` rad more on ``joint`` from ``t0``;
    the set-point of that joint at every actor step, as (t, q_sp)."""
    j = w.servo.joints.index(joint)
    q0 = w.servo.q_sp.copy()
    out = []
    t = 0.0
    while t < t_end - 1e-9:
        target = q0.copy()
        if t >= t0 - 1e-9:
            target[j] += delta
        w.robot.command(target)
        t += 0.004
        w.step_until(t)
        out.append((t, float(w.servo.q_sp[j])))
    return q0[j], out


def test_a_stuck_servo_holds_its_set_point(worlds):
    w = worlds(_scenario([{"kind": "servo_stuck", "start": 0.1, "duration": 0.3,
                           "joint": "right_w1"}]))
    q0, sp = _commanded_step(w, "right_w1", 0.2, 0.2, 0.6)
    held = [s for t, s in sp if 0.2 <= t < 0.4]
    assert max(abs(s - q0) for s in held) < 1e-12
    assert sp[-1][1] == pytest.approx(q0 + 0.2, abs=1e-12)     # free again: reached


def test_a_lagging_servo_follows_a_first_order_lag(worlds):
    tau = 0.5
    w = worlds(_scenario([{"kind": "servo_lag", "start": 0.0, "joint": "right_w2",
                           "time_constant": tau}]))
    q0, sp = _commanded_step(w, "right_w2", 0.1, 0.2, 1.2)
    # the command is released command_delay (4 ms) after it is sent; the set-point's
    # update at that step integrates the actor period (4 ms) before it towards the new
    # command, and from there closes the gap as 1 - exp(-(t - t_a) / tau), exactly
    t_rel = 0.2 + w.scenario.robot.servo.command_delay - 0.004
    for t, s in sp:
        if t > t_rel + 1e-9:
            expected = q0 + 0.1 * (1.0 - math.exp(-(t - t_rel) / tau))
            assert s == pytest.approx(expected, abs=1e-9), t
    assert 0.08 < sp[-1][1] - q0 < 0.09                         # 1 - e^-2 = 0.865
