"""Faults inside the loop (issue 16): each fault, injected world-side, is detected
controller-side and answered (stop or slow, said in the log), and no command is
ever non-finite or past a limit while it acts; a clean carry raises no alarm.

The monitors alone, on stand-in ticks: the F/T gate, the servo and
load monitors, the command guard."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.conftest import ROOT
from tests.transport.conftest import clear_scenario


@pytest.fixture(scope="module")
def runs():
    """Each fault run once for the module (each a few seconds of simulated time)."""
    from wbc.transport.fault_runs import run_fault

    cache: dict = {}

    def get(name, monitors=True):
        key = (name, monitors)
        if key not in cache:
            cache[key] = run_fault(name, monitors=monitors)
        return cache[key]

    return get


def _carry_a_max() -> np.ndarray:
    """The carry stack's joint acceleration limit (rad/s², tasks/carry.yaml)."""
    from wbc.stack import load_stack

    stack = load_stack(ROOT / "tasks" / "carry.yaml")
    return next(lim for lim in stack.limits if lim.name == "joint_acceleration").a_max


def _t(msg: str) -> float:
    return float(msg[2:msg.index(":")])


def _first(run, words: str) -> str:
    hits = [m for m in run.log.messages if words in m]
    assert hits, f"no message with {words!r} in {run.log.messages}"
    return hits[0]


# ------------------------------------------------------------ every fault: commands
@pytest.mark.parametrize("name", ["ft_stale", "ft_spike", "ft_nan", "camera_dropout",
                                  "partner_release", "obstacle_appear", "servo_stuck",
                                  "servo_lag"])
def test_no_command_is_ever_non_finite_or_past_a_limit(runs, name):
    run = runs(name)
    c = run.check
    assert c["commands"] == len(run.sent) > 100
    assert c["finite"] and c["within_position"] and c["within_velocity"], c
    # the motion θ_d moves no faster than the velocity limits allow, and the command
    # sent, θ_d plus the self-motion's lead (a torque feed-forward whose change is
    # held to v_max dt a tick, wbc/control/servo_lead.py), steps by at most twice
    # that; the safe stop, which sends no lead, within v_max dt
    dt = run.log.t[1] - run.log.t[0]
    theta = np.array(run.log.q_cmd)
    assert np.all(np.abs(np.diff(theta, axis=0)) <= run.limits["v_max"] * dt + 1e-9)
    assert c["max_step_ratio"] <= 2.0 + 1e-9 and c["stop_step_ratio"] <= 1.0 + 1e-9, c
    lim = run.limits
    q = np.array([s[1] for s in run.sent])
    assert np.all(q >= lim["q_min"]) and np.all(q <= lim["q_max"])


# ---------------------------------------------------------------------- F/T faults
def test_a_stale_sensor_holds_then_resumes_and_a_silent_one_stops(runs):
    run = runs("ft_stale")
    L = run.log
    t = np.array(L.t)
    status = np.array(L.force_status)
    first = (t >= 1.5) & (t < 1.8) & (status == "stale")
    assert first.any()
    q_cmd = np.array(L.q_cmd)
    assert np.ptp(q_cmd[first], axis=0).max() < 1e-12            # held still
    # stale 0.1 s after the last sample before the fault (at most one period before it)
    assert 1.5 - 0.02 + 0.1 <= _t(_first(run, "stale (no valid sample")) <= 1.5 + 0.11
    assert 1.8 <= _t(_first(run, "fresh again: resuming")) <= 1.82
    # the second one lasts: stale at 2.6 + 0.1 s, stop at 2.6 + 0.5 s (the last sample
    # before it is at most one period older)
    assert "force sensor silent" in L.stopped
    assert 2.6 + 0.5 - 0.02 <= t[-1] <= 2.6 + 0.5 + 0.01


def test_a_spike_is_rejected_and_the_arm_not_thrown(runs):
    run, bare = runs("ft_spike"), runs("ft_spike", monitors=False)
    assert _t(_first(run, "seq 80 (t = 1.600 s) rejected: a jump of")) == pytest.approx(1.6)
    assert "after 3 rejected" in _first(run, "accepted again (seq 113)")    # 2.20-2.24
    assert run.log.stopped is None
    f_err = np.abs(np.array(run.log.f_meas) - np.array(run.log.f_d))
    f_bare = np.abs(np.array(bare.log.f_meas) - np.array(bare.log.f_d))
    t = np.array(run.log.t)
    after = t > 1.5
    assert f_err[after].max() < 2.0 < 15.0 < f_bare[after].max()   # the filter saw nothing
    # without the gate the offset swings by millimetres at each spike; with it, it
    # moves as the carry asks (the same as the bare run until the first spike)
    off, off_b = np.array(run.log.offset_n), np.array(bare.log.offset_n)
    np.testing.assert_array_equal(off[t < 1.6], off_b[t < 1.6])
    swing = np.abs(np.diff(off[after])).max()
    assert swing < 0.25 * np.abs(np.diff(off_b[after])).max()


def test_a_nan_sample_is_rejected_and_many_of_them_stop_the_arm(runs):
    run = runs("ft_nan")
    assert "rejected: not finite" in _first(run, "seq 80 (t = 1.600 s)")
    assert "accepted again (seq 81) after 1 rejected" in _first(run, "accepted again")
    assert np.all(np.isfinite(np.array(run.log.f_meas)[np.array(run.log.t) > 0.1]))
    assert "force sensor silent" in run.log.stopped
    assert 2.2 + 0.5 - 0.02 <= run.log.t[-1] <= 2.2 + 0.5 + 0.01


# ------------------------------------------------------------------------- camera
def test_a_camera_dropout_slows_then_holds_then_resumes(runs):
    run = runs("camera_dropout")
    t, pace = np.array(run.log.t), run.series["pace"]
    age = run.series["frame_age"]
    assert np.all(pace[(t > 0.3) & (t < 1.55)] == 1.0)
    slow = (pace > 0.0) & (pace < 1.0)
    assert slow.any() and t[slow].min() >= 1.5 and age[slow].min() > 0.1
    held = pace == 0.0
    assert held.any() and t[held & (t > 0.3)].min() > t[slow].min()   # slow first, then hold
    q_cmd = np.array(run.log.q_cmd)
    assert np.ptp(q_cmd[held & (t > 0.3)], axis=0).max() < 1e-12      # held still
    assert np.all(pace[t > 2.35] == 1.0) and run.log.stopped is None   # frames back
    for words in ("obstacle source stale", "obstacle source silent", "fresh again: full pace"):
        _first(run, words)


# ------------------------------------------------------------------------ partner
def test_the_partner_letting_go_stops_the_arm_where_it_is(runs):
    run, bare = runs("partner_release"), runs("partner_release", monitors=False)
    assert "load lost" in run.log.stopped and "partner let go" in run.log.stopped
    assert 2.0 < run.log.t[-1] < 2.0 + 0.5                  # released at 2.0 s over 0.2 s
    # without the monitor the admittance chases the lost box at its approach rate
    off_stop = run.log.offset_n[-1]
    assert bare.log.offset_n[-1] > off_stop + 0.01
    assert bare.log.stopped is None


# ----------------------------------------------------------------------- obstacle
def test_an_obstacle_inside_L_min_holds_the_carry_while_the_repulsion_clears_it(runs):
    run = runs("obstacle_appear")
    t, d, pace = np.array(run.log.t), np.array(run.log.min_dist), run.series["pace"]
    appear = t >= 1.8
    assert d[appear][0] < 0.05                               # appears inside L_min / 2
    msg = _first(run, "inside L_min = 100 mm")
    assert _t(msg) == pytest.approx(1.8) and "repulsion at its maximum" in msg
    inside_hold = appear & (d < 0.05)
    assert np.all(pace[inside_hold] == 0.0)                  # the phase held ...
    assert np.array(run.log.beta)[inside_hold].max() == 0.0  # ... the repulsion at full
    x_d = np.array(run.log.x_d)
    assert np.ptp(x_d[inside_hold], axis=0).max() < 1e-12    # the DMP target did not move
    between = appear & (d > 0.05) & (d < 0.1)
    factor = (d[between] - 0.05) / 0.05
    assert np.all(pace[between] <= factor + 1e-9)            # slowed in proportion
    clear = t[appear & (d > 0.1)]
    assert clear.min() < 1.8 + 1.0                           # pushed clear within 1 s
    _first(run, "back outside L_min")
    assert run.log.stopped is None
    assert not [e for e in run.events if e.kind == "collision"]


# -------------------------------------------------------------------------- servo
@pytest.mark.parametrize("name, joint", [("servo_stuck", "right_e1"),
                                         ("servo_lag", "right_s0")])
def test_a_servo_that_does_not_follow_holds_then_stops_naming_the_joint(runs, name, joint):
    run = runs(name)
    assert run.log.stopped.startswith(f"servo fault: joint {joint} does not follow")
    msg = _first(run, f"joint {joint} is")
    t_hold = _t(msg)
    assert "holding the arm" in msg
    t = np.array(run.log.t)
    held = t >= t_hold
    q_cmd = np.array(run.log.q_cmd)
    # held from the detection: the hold decelerates within the carry's joint
    # acceleration limit (Stack.stop_command; a step to q' = 0 is what the limit
    # forbids), then stays put
    dt = t[1] - t[0]
    v = np.diff(q_cmd[held], axis=0) / dt
    a_max = _carry_a_max()                                     # tasks/carry.yaml
    assert np.all(np.abs(np.diff(v, axis=0)) <= a_max * dt + 1e-9)
    rest = int(np.ceil(np.abs(v[0]) / (a_max * dt)).max()) + 1
    assert rest < len(v) - 2
    assert np.ptp(q_cmd[held][rest + 1:], axis=0).max() < 1e-12
    assert run.log.t[-1] == pytest.approx(t_hold + 0.2 - 0.01, abs=0.011)
    gap = run.series["servo_gap"]
    j = run.joint_names.index(joint)
    assert abs(gap[t < t_hold - 1e-6][-1, j]) <= 0.12 < abs(gap[np.isclose(t, t_hold)][0, j])
    others = np.delete(gap, j, axis=1)
    assert np.abs(others).max() < 0.06


# ------------------------------------------------------- a clean carry: no alarm
def _carry(monitors: bool, obstacles: bool, duration: float):
    from wbc.config.carry import CarryConfig, MonitorConfig
    from wbc.control.admittance import AdmittanceController
    from wbc.stack import load_stack
    from wbc.transport.experiments import CARRY_STACK
    from wbc.transport.loop import CarryController
    from wbc.transport.sources import TruthObstacles
    from wbc.transport.teach import TeacherStage, TeacherStyle
    from wbc.world.box import slip_threshold
    from wbc.world.scenario import default_scenario_path, load_scenario
    from wbc.world.world import World

    sc = load_scenario(default_scenario_path()) if obstacles else clear_scenario()
    sc.camera.enabled = False
    world = World(sc)
    try:
        stack = load_stack(CARRY_STACK)
        stack.robot.update(world.robot.joint_state().q)
        stage = TeacherStage(stack.robot.ee_pose().translation.copy(),
                             np.asarray(sc.carry.displacement), sc.carry.duration,
                             slip_threshold(sc.box.mass, sc.box.friction),
                             TeacherStyle(1.0, 0.0, np.zeros(3), 1.0))
        cfg = CarryConfig(start_time=sc.carry.start_time, resync=0.1 if not monitors else 0.15,
                          monitors=MonitorConfig(enabled=monitors))
        ctrl = CarryController(world.robot, stack, stage, cfg, admittance=AdmittanceController(),
                               obstacles=TruthObstacles(world.truth, 0.6) if obstacles else None)
        ctrl.run(duration)
        return ctrl.log
    finally:
        world.close()


def test_a_clean_carry_past_the_forearm_raises_no_alarm_and_changes_nothing():
    on, off = _carry(True, True, 5.5), _carry(False, True, 5.5)
    assert on.stopped is None and on.messages == []
    assert min(on.min_dist) < 0.2                            # the forearm came near
    for k in ("q_cmd", "q", "f_raw", "f_meas", "offset", "beta"):
        np.testing.assert_array_equal(np.array(getattr(on, k)), np.array(getattr(off, k)),
                                      err_msg=k)


# ------------------------------------------------------------ the monitors alone
def _ws(f_z: float, t: float, seq: int, bad: bool = False):
    from wbc.interface import WrenchSample

    f = np.array([0.0, 0.0, -f_z])
    if bad:
        f[1] = np.nan
    return WrenchSample(t, seq, f, np.zeros(3), "ft")


def test_the_wrench_gate_rejects_nan_and_spikes_and_accepts_a_new_level():
    from wbc.control.wrench_gate import WrenchGate

    g = WrenchGate(max_jump=15.0, confirm=4)
    assert g.check(_ws(10.0, 0.0, 0)) is None
    assert g.check(_ws(24.9, 0.02, 1)) is None               # 14.9 N: a carry can't, but ok
    assert g.check(_ws(10.0, 0.04, 2)) is None
    assert g.check(_ws(10.0, 0.06, 3, bad=True)) == "not finite"
    assert "jump of 40.0 N" in g.check(_ws(50.0, 0.08, 4))
    assert g.check(_ws(10.5, 0.10, 5)) is None and g.rejected == 0
    # a level that really changed: the 4th agreeing sample in a row is accepted ...
    assert [g.check(_ws(40.0 + k, 0.12 + 0.02 * k, 6 + k)) is None for k in range(4)] == \
        [False, False, False, True]
    # ... but samples that disagree with each other start the count again
    assert [g.check(_ws(v, 1.0 + 0.02 * k, 20 + k)) is None
            for k, v in enumerate((0.0, 80.0, 0.0, 80.0, 0.0))] == [False] * 5
    with pytest.raises(ValueError, match="max_jump"):
        WrenchGate(max_jump=math.nan)
    with pytest.raises(ValueError, match="confirm"):
        WrenchGate(confirm=1)


def _tick(t=1.0, **kw):
    from wbc.transport.tick import Tick

    tick = Tick(int(round(t * 100)), 1000, t, 0.0)
    for k, v in kw.items():
        setattr(tick, k, v)
    return tick


def test_the_load_monitor_needs_a_lasting_collapse_after_the_cue():
    from wbc.transport.monitors import LoadMonitor

    m = LoadMonitor(dt=0.01, start_time=1.0, fraction=0.3, time=0.15, min_force=2.0)
    tick = _tick(t=0.5, f_meas=0.0, f_d=10.0, force_status="ok")      # before the cue
    m(tick)
    assert tick.stop is None and not tick.messages
    stops = []
    for k in range(30):
        f = 1.0 if k != 5 else 5.0          # below 0.3 x 10 N, but for one good tick
        status = "stale" if k == 2 else "ok"                # (a stale tick is not judged)
        tick = _tick(t=1.0 + 0.01 * k, f_meas=f, f_d=10.0, force_status=status)
        m(tick)
        stops.append(tick.stop)
    # low from k = 6 (1.06 s) on: stopped 0.15 s later, at k = 21
    assert [k for k, s in enumerate(stops) if s][:1] == [21]
    assert "load lost" in stops[21] and "partner let go" in stops[21]
    tick = _tick(t=2.0, f_meas=0.0, f_d=1.0, force_status="ok")      # nothing expected
    LoadMonitor(0.01, 1.0)(tick)
    assert tick.stop is None


def test_the_servo_monitor_integrates_the_controllers_own_increments():
    from wbc.transport.monitors import ServoMonitor

    m = ServoMonitor(("a", "b"), dt=0.01, error=0.12, time=0.2)
    inc = np.array([0.002, 0.0125])           # the controller's step each tick
    q, base, sent = np.zeros(2), np.zeros(2), None
    held_at = None
    for k in range(40):
        if k:                               # a follows exactly, b is stuck at 0
            q = np.array([sent[0], 0.0])
        base = q.copy() if k in (0, 5) else sent      # k = 5: the loop re-synchronised
        tick = _tick(t=0.01 * k, q=q, q_base=base, q_prev=sent)
        m(tick)
        if k:                               # the reference grows by the increments anyway
            np.testing.assert_allclose(m.gap, [0.0, -0.0125 * min(k, held_at or k)],
                                       atol=1e-12)        # (held: no increment)
        if tick.hold and held_at is None:
            held_at = k
            assert "joint b is -0.125 rad off" in tick.messages[0]
        if tick.stop:
            break
        sent = base + (0.0 if tick.hold else inc)   # a hold commands θ_c itself
    assert held_at == 10                    # 0.125 rad > 0.12 rad
    assert k == 10 + 20 and "joint b does not follow" in tick.stop     # 0.2 s later


def test_the_command_guard_stops_on_nan_and_clips_to_the_limits(root):
    from wbc.robot.model import load_robot
    from wbc.transport.monitors import CommandGuard

    model = load_robot(root / "robots" / "baxter.yaml")
    g = CommandGuard(model)
    lim = model.limits
    q = 0.5 * (lim.q_min + lim.q_max)
    tick = _tick(q_cmd=q.copy(), dq_cmd=np.zeros_like(q))
    g(tick)
    assert tick.stop is None and not tick.messages
    bad = q.copy()
    bad[2] = np.nan
    tick = _tick(q_cmd=bad, dq_cmd=np.zeros_like(q))
    g(tick)
    assert tick.stop.startswith("non-finite command")
    far = q.copy()
    far[0] = lim.q_max[0] + 0.3
    v = np.zeros_like(q)
    v[3] = -2.0 * lim.v_max[3]
    tick = _tick(q_cmd=far, dq_cmd=v)
    g(tick)
    assert tick.q_cmd[0] == lim.q_max[0] and tick.dq_cmd[3] == -lim.v_max[3]
    assert "clipped" in tick.messages[0] and model.joint_names[0] in tick.messages[0]


def test_the_fault_runs_write_their_figure_and_summary(tmp_path):
    import json

    from wbc.transport.fault_runs import run_faults

    res = run_faults(tmp_path, names=["partner_release"])
    assert (tmp_path / "fault_partner_release.png").stat().st_size > 10_000
    saved = json.loads((tmp_path / "faults.json").read_text())
    r = saved["faults"]["partner_release"]
    assert r["stopped"].startswith("load lost") and r["commands"]["finite"]
    assert res["figures"] == [str(tmp_path / "fault_partner_release.png")]


def test_the_cli_refuses_options_the_fault_runs_do_not_take(tmp_path):
    from wbc.cli import main

    assert main(["experiment", "faults", "--out", str(tmp_path / "f"), "--seed", "3"]) == 2


def test_the_safe_stop_steps_within_the_velocity_limits():
    from wbc.transport.stages import Send

    class Robot:
        def __init__(self):
            self.sent = []

        def command(self, q, dq=None):
            self.sent.append(np.array(q))

    robot = Robot()
    send = Send(robot, v_max=np.array([1.0, 2.0]), dt=0.01)
    prev = np.array([0.5, 0.5])
    out = send.stop(_tick(q=np.array([0.7, 0.49]), q_prev=prev))
    np.testing.assert_allclose(out, [0.51, 0.49])          # 0.01 rad a tick at most on a
    out = send.stop(_tick(q=np.array([np.nan, 0.49]), q_prev=prev))
    np.testing.assert_array_equal(out, prev)               # broken encoders: the last command
    np.testing.assert_array_equal(Send(robot).stop(_tick(q=np.array([0.7, 0.49]), q_prev=prev)),
                                  [0.7, 0.49])             # no limits given: the measured joints
