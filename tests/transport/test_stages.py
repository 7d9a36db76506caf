"""The carry tick's stages one at a time (wbc.transport.stages), on stand-ins: no world."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from wbc.interface import JointState, WrenchSample
from wbc.profiles import min_jerk
from wbc.robot.capsules import ClosestPair
from wbc.transport.tick import ControlLog, Tick


def _tick(k=0, t=0.0, t0=0.0, q_prev=None, **fields) -> Tick:
    tick = Tick(k, 10, t, t0, q_prev)
    for name, v in fields.items():
        setattr(tick, name, v)
    return tick


def _wrench(squeeze: float, t: float = 0.0, seq: int = 0) -> WrenchSample:
    return WrenchSample(t, seq, np.array([0.3, -0.2, -squeeze]), np.zeros(3), "ee")


def _pair(d: float) -> ClosestPair:
    return ClosestPair("elbow", 1, np.zeros(3), np.array([d, 0.0, 0.0]), d,
                       np.array([-1.0, 0.0, 0.0]))


class Robot:
    """Joint state and F/T sample set by the test; commands recorded."""

    def __init__(self, q) -> None:
        self.q = np.asarray(q, float)
        self.sample: WrenchSample | None = None
        self.sent: list[tuple] = []

    def joint_state(self) -> JointState:
        return JointState(0.0, self.q.copy(), np.zeros_like(self.q), ("a", "b"))

    def wrench(self):
        return self.sample

    def command(self, q, dq=None) -> None:
        self.sent.append((np.array(q), None if dq is None else np.array(dq)))


class Model:
    """An EE pose that follows q: translation (q0, q1, 0), rotation about z by q0."""

    def update(self, q) -> None:
        self.q = np.asarray(q, float)

    def ee_pose(self) -> pin.SE3:
        return pin.SE3(pin.utils.rotate("z", float(self.q[0])),
                       np.array([self.q[0], self.q[1], 0.0]))


# ------------------------------------------------------------------ sense
def test_sense_reads_the_robot_and_integrates_from_the_previous_command():
    from wbc.transport.stages import Sense

    robot = Robot([0.2, 0.5])
    robot.sample = _wrench(7.0)
    sense = Sense(robot, Model(), "command", resync=0.1)
    first = _tick()
    sense(first)
    np.testing.assert_array_equal(first.q, [0.2, 0.5])
    np.testing.assert_array_equal(first.q_base, first.q)       # first tick: the measurement
    assert first.q_base is not first.q
    np.testing.assert_allclose(first.ee, [0.2, 0.5, 0.0])
    np.testing.assert_allclose(first.R, pin.utils.rotate("z", 0.2))
    assert first.wrench is robot.sample
    # then θ_c is the previous command, and the orientation the first tick's
    robot.q = np.array([0.25, 0.5])
    prev = np.array([0.3, 0.45])
    second = _tick(1, 0.01, q_prev=prev)
    sense(second)
    assert second.q_base is prev and not second.messages
    np.testing.assert_allclose(second.R, pin.utils.rotate("z", 0.2))
    np.testing.assert_allclose(second.ee, [0.25, 0.5, 0.0])
    # a command more than resync off the measurement is pulled back to it
    third = _tick(2, 0.02, q_prev=np.array([0.25, 0.62]))
    sense(third)
    np.testing.assert_array_equal(third.q_base, robot.q)
    assert third.messages == ["t=0.02: reference re-synchronised to the measured joints "
                              "(off by 0.120 rad)"]
    # the literal (A30): always from the measurement
    lit = Sense(robot, Model(), "measured")
    tick = _tick(q_prev=prev)
    lit(tick)
    np.testing.assert_array_equal(tick.q_base, robot.q)


# -------------------------------------------------------------- obstacles
def test_obstacles_give_the_pairs_at_the_measured_joints_and_the_pace():
    from wbc.transport.stages import Obstacles

    class Source:
        speed_scale = 0.4

        def pairs(self, t, q):
            self.asked = (t, np.array(q))
            return [_pair(0.3)]

    src = Source()
    tick = _tick(t=2.5, q=np.array([0.1, 0.2]))
    Obstacles(src)(tick)
    assert src.asked[0] == 2.5 and np.array_equal(src.asked[1], [0.1, 0.2])
    assert tick.pairs[0].distance == 0.3 and tick.pace == 0.4 and tick.hold is None
    src.speed_scale = 0.0                   # a camera silent too long: hold the arm
    tick = _tick(q=np.zeros(2))
    Obstacles(src)(tick)
    assert tick.pace == 0.0 and tick.hold is not None


# ---------------------------------------------------------------- targets
class Stage:
    """A stage whose position is the phase time and force 10 N + phase time."""

    force = object()

    def __init__(self) -> None:
        self.s, self.steps = 0.0, []

    def step(self, dt):
        self.steps.append(dt)
        self.s += dt
        return SimpleNamespace(position=np.array([self.s, 0.0, 0.0]),
                               velocity=np.array([1.0, 0.0, 0.0]), force=10.0 + self.s)


def test_targets_hold_the_start_until_the_cue_then_advance_at_the_pace():
    from wbc.transport.stages import Targets

    stage = Stage()
    tg = Targets(stage, dt=0.01, start_time=1.0, grasp_ramp=0.5)
    assert stage.steps == [0.0]                     # the start sample, taken once
    tick = _tick(t=0.5, pace=1.0)
    tg(tick)
    assert tick.sample is tg.start and not tick.moving and stage.steps == [0.0]
    tick = _tick(t=1.0, pace=0.5)
    tg(tick)
    assert tick.moving and stage.steps == [0.0, 0.005]
    assert tick.sample.position[0] == pytest.approx(0.005)
    held = tick.sample
    tick = _tick(t=1.01, pace=0.0)                  # pace 0: the last sample, held
    tg(tick)
    assert tick.sample is held and not tick.moving and len(stage.steps) == 2


def test_the_expected_squeeze_is_ramped_in_over_grasp_ramp():
    from wbc.transport.stages import Targets

    tg = Targets(Stage(), dt=0.01, start_time=10.0, grasp_ramp=0.5)   # holding the start
    for t, scale in ((0.0, 0.0), (0.125, min_jerk(0.25)), (0.25, 0.5), (0.5, 1.0), (0.9, 1.0)):
        tick = _tick(t=2.0 + t, t0=2.0)            # from the run's start, not the clock's
        tg(tick)
        assert tick.f_d == pytest.approx(10.0 * scale, abs=1e-12)
    tick = _tick(t=0.0)
    Targets(Stage(), dt=0.01, grasp_ramp=0.0)(tick)
    assert tick.f_d == 10.0


# ------------------------------------------------------------------ force
def test_without_admittance_the_offset_is_zero_and_the_squeeze_is_the_raw_sample():
    from wbc.transport.stages import Force

    tick = _tick(t=1.2, wrench=_wrench(6.5), f_d=8.0)
    Force(None, 0.01)(tick)
    assert tick.force_status == "off" and tick.f_meas == 6.5
    assert not tick.offset.any() and not tick.offset_rate.any() and tick.offset_n == 0.0
    tick = _tick(t=1.2, f_d=8.0)
    Force(None, 0.01)(tick)
    assert np.isnan(tick.f_meas)


def test_force_steps_the_admittance_in_the_force_frame():
    """The sample goes in as the robot-on-box force, ``(0, 0, f_d)`` as the goal,
    the gain scale and the integral flag of the grasp; the offset and its rate
    come out turned into the world by R."""
    from wbc.control.admittance import AdmittanceController, AdmittanceGains
    from wbc.transport.stages import Force

    R = pin.utils.rotate("x", 0.4) @ pin.utils.rotate("z", -1.1)
    gains = AdmittanceGains(K_i=[0.0, 0.0, 3.0])
    adm, ref = AdmittanceController(gains), AdmittanceController(gains)
    force = Force(adm, 0.01, start_time=1.0, grasp_gain=0.5, grasp_release=0.5)
    for k in range(160):
        t = 0.3 + 0.01 * k
        ws = _wrench(5.0 + 0.01 * k, t=0.3 + 0.02 * (k // 2), seq=k // 2)   # 50 Hz
        tick = _tick(k, t, wrench=ws, f_d=9.0, R=R)
        force(tick)
        ref.observe(ws.t, ws.seq, np.array([-0.3, 0.2, 5.0 + 0.01 * k]))
        off = ref.step(t, 0.01, np.array([0.0, 0.0, 9.0]), force.gain_scale(t),
                       integrate=t >= 1.0)
        np.testing.assert_allclose(tick.offset, R @ off, atol=1e-15)
        np.testing.assert_allclose(tick.offset_rate, R @ ref.rate, atol=1e-15)
        assert tick.offset_n == off[2] and tick.f_meas == ref.force[2]
        assert tick.force_status == "ok" and tick.hold is None and tick.stop is None
    assert adm.integral[2] == ref.integral[2] != 0.0       # integrating after the cue
    assert tick.offset_n > 0                               # too little squeeze: closes in


def test_the_grasp_gain_returns_to_one_after_the_cue():
    from wbc.transport.stages import Force

    f = Force(None, 0.01, start_time=1.0, grasp_gain=0.4, grasp_release=0.5)
    assert f.gain_scale(0.2) == f.gain_scale(1.0) == pytest.approx(0.4)
    assert f.gain_scale(1.25) == pytest.approx(0.4 + 0.6 * 0.5)
    assert f.gain_scale(1.5) == f.gain_scale(3.0) == pytest.approx(1.0)
    snap = Force(None, 0.01, start_time=1.0, grasp_gain=0.4, grasp_release=0.0)
    assert snap.gain_scale(0.999) == pytest.approx(0.4) and snap.gain_scale(1.0) == 1.0


def test_a_stale_sensor_holds_the_arm_and_a_silent_one_stops_the_run():
    from wbc.control.admittance import AdmittanceController
    from wbc.transport.stages import Force

    adm = AdmittanceController(stale_after=0.1, stop_after=0.5)
    force = Force(adm, 0.01)
    tick = _tick(t=0.0, wrench=_wrench(5.0), f_d=5.0)
    force(tick)
    assert tick.hold is None and tick.stop is None
    tick = _tick(t=0.2, wrench=_wrench(5.0), f_d=5.0)       # the same sample, 0.2 s old
    force(tick)
    assert tick.force_status == "stale" and tick.hold is not None and tick.stop is None
    tick = _tick(t=0.6, wrench=_wrench(5.0), f_d=5.0)
    force(tick)
    assert tick.force_status == "stop" and tick.stop == \
        "force sensor silent for 0.5 s at t = 0.60 s (no fresh, valid F/T sample)"


# ------------------------------------------------------------------ stack
class Pose:
    def set_target(self, pose, velocity=None):
        self.target, self.velocity = pose, np.array(velocity)

    def set_offset(self, offset):
        self.offset = np.array(offset)


class Limit:
    def __init__(self) -> None:
        self.sent = []

    def command_sent(self, dq):
        self.sent.append(np.array(dq))


class FakeStack:
    def __init__(self, beta=1.0, ok=True) -> None:
        self.last_beta, self.ok = beta, ok
        self.limits = [Limit()]
        self.steps = []
        self.stops = []

    def step(self, q, pairs, q_ref=None):
        self.steps.append((q, pairs, q_ref))
        return SimpleNamespace(q_target=q_ref + 0.01, q_dot=np.ones_like(q), ok=self.ok,
                               beta=0.7, message="level 0 not solved")

    def stop_command(self, q_ref):   # (Stack.stop_command: no acceleration limit here)
        self.stops.append(q_ref)
        return np.zeros_like(q_ref), "holding position"


class Policy:
    def __init__(self) -> None:
        self.calls = []

    def update(self, k, q, free, ref):
        self.calls.append((k, free, ref))


def _solve_tick(**kw):
    sample = SimpleNamespace(position=np.array([0.5, 0.1, 0.3]),
                             velocity=np.array([0.0, 0.2, 0.0]))
    fields = dict(q=np.array([0.1, 0.2]), q_base=np.array([0.11, 0.19]),
                  ee=np.array([0.49, 0.1, 0.31]),
                  R=pin.utils.rotate("y", 0.3), sample=sample, moving=True, pace=0.5,
                  offset=np.array([0.0, 0.0, 0.004]), offset_rate=np.array([0.0, 0.0, 0.01]),
                  pairs=[_pair(0.4)])
    fields.update(kw)
    return _tick(**fields)


def test_the_pose_target_carries_the_offset_its_rate_and_the_sag_integral():
    """x^_d = x_d + Δx at R; x^_d' = pace x_d' + Δx' + sag e + avoid (1 - β) e_z z,
    e = x^_d - x."""
    from wbc.transport.stages import Solve

    stack, pose = FakeStack(beta=0.25), Pose()
    solve = Solve(stack, pose, Policy(), None, "command", sag_gain=2.0, avoid_sag_gain=8.0)
    tick = _solve_tick(ee=np.array([0.49, 0.105, 0.31]))
    solve(tick)
    x_d, off = tick.sample.position, tick.offset
    np.testing.assert_allclose(pose.target.translation, x_d)
    np.testing.assert_allclose(pose.target.rotation, tick.R)
    np.testing.assert_allclose(pose.offset, off)
    e = x_d + off - tick.ee
    assert np.all(np.abs(e) > 1e-4)                     # every axis has an error
    expect = 0.5 * tick.sample.velocity + tick.offset_rate + 2.0 * e + [0, 0, 6.0 * e[2]]
    np.testing.assert_allclose(pose.velocity[:3], expect, rtol=1e-12)
    assert not pose.velocity[3:].any()
    # a stage not moving feeds no DMP velocity; the literal (A30) no sag integral
    Solve(stack, pose, Policy(), None, "measured", 2.0, 8.0)(_solve_tick(moving=False))
    np.testing.assert_allclose(pose.velocity[:3], [0.0, 0.0, 0.01])


def test_the_stack_is_solved_from_the_integration_base_after_the_posture_policy():
    from wbc.transport.stages import Solve

    stack, policy, ref = FakeStack(beta=1.0), Policy(), object()
    tick = _solve_tick(k=3)
    Solve(stack, Pose(), policy, ref)(tick)
    q, pairs, q_ref = stack.steps[0]
    assert q is tick.q and pairs is tick.pairs and q_ref is tick.q_base
    assert policy.calls == [(3, True, ref)]
    np.testing.assert_allclose(tick.q_cmd, tick.q_base + 0.01)
    assert tick.ok and tick.beta == 0.7 and not tick.messages
    stack.last_beta = 0.99                        # an obstacle within L_max last tick
    Solve(stack, Pose(), policy, ref)(_solve_tick(k=4))
    assert policy.calls[-1] == (4, False, ref)
    stack.ok = False                              # an unsolved tick says why
    tick = _solve_tick(t=1.5)
    Solve(stack, Pose(), policy, ref)(tick)
    assert not tick.ok and tick.messages == ["t=1.50: level 0 not solved"]


def test_a_hold_tick_commands_the_integration_base_and_tells_the_limits():
    from wbc.transport.stages import Solve

    stack, policy = FakeStack(beta=0.4), Policy()
    tick = _solve_tick(hold="stale")
    Solve(stack, Pose(), policy, object())(tick)
    assert not stack.steps and not policy.calls
    np.testing.assert_array_equal(tick.q_cmd, tick.q_base)
    assert tick.q_cmd is not tick.q_base
    assert not tick.dq_cmd.any() and tick.ok and tick.beta == 0.4
    np.testing.assert_array_equal(stack.limits[0].sent[0], np.zeros(2))
    assert stack.stops == [tick.q_base]          # the stack's safe stop, from θ_c


@pytest.mark.parametrize("engine", ["python", "native"])
def test_the_stack_stage_gives_the_first_levels_residual(engine, root):
    """``tick.residual`` is the pose task's ``|A q' - b|`` at the measured joints
    (its rows from the task itself, after the stage set its target): ~0 where
    the command realises the task, and the shortfall where the acceleration
    limit leaves no command that does (from rest, 1 m/s asked at once)."""
    from wbc.stack import load_stack
    from wbc.transport.stages import Solve

    stack = load_stack(root / "tasks" / "carry.yaml")
    stack.use_engine(engine)
    robot, pose = stack.robot, stack.task("pose")
    q = 0.5 * (robot.limits.q_min + robot.limits.q_max)
    robot.update(q)
    T = robot.ee_pose()
    solve = Solve(stack, pose, Policy(), None, "measured")
    for speed, met in ((0.005, True), (1.0, False)):
        sample = SimpleNamespace(position=T.translation + [0.0, 0.001, 0.0],
                                 velocity=np.array([0.0, speed, 0.0]))
        tick = _solve_tick(q=q, q_base=q, ee=T.translation.copy(), R=T.rotation, pairs=[],
                           sample=sample, pace=1.0, offset=np.zeros(3),
                           offset_rate=np.zeros(3))
        for lim in stack.limits:     # (from rest: the acceleration limit's previous command)
            lim.command_sent(np.zeros(robot.nv))
        solve(tick)
        assert tick.ok
        robot.update(q)
        A, b = pose.compute_rows(robot)
        independent = float(np.linalg.norm(A @ tick.dq_cmd - b))
        assert tick.residual == pytest.approx(independent, rel=1e-6, abs=1e-12)
        assert (tick.residual < 1e-8) == met, tick.residual
    held = _solve_tick(hold="stale", q=q, q_base=q, pairs=[])
    solve(held)
    assert np.isnan(held.residual)                 # (no solve on a hold tick)


# ---------------------------------------------------------- command, log
def test_send_sends_the_command_and_keeps_a_copy_for_the_next_tick():
    from wbc.transport.stages import Send

    robot = Robot([0.0, 0.0])
    tick = _tick(q=np.array([0.1, 0.2]), q_cmd=np.array([0.3, 0.4]), dq_cmd=np.array([1.0, 2.0]))
    send = Send(robot)
    send(tick)
    np.testing.assert_array_equal(robot.sent[0][0], [0.3, 0.4])
    np.testing.assert_array_equal(robot.sent[0][1], [1.0, 2.0])
    np.testing.assert_array_equal(tick.q_sent, [0.3, 0.4])
    assert tick.q_sent is not tick.q_cmd
    send.stop(tick)                               # the safe stop: the measured joints
    np.testing.assert_array_equal(robot.sent[1][0], [0.1, 0.2])
    assert robot.sent[1][1] is None


def test_send_adds_the_servo_lead_to_what_it_sends_not_to_the_next_ticks_command():
    from wbc.transport.stages import Send

    class Lead:
        def __init__(self) -> None:
            self.calls, self.resets = [], 0

        def __call__(self, q, q_cmd, dq_cmd, weight):
            self.calls.append((np.array(q), np.array(q_cmd), np.array(dq_cmd), weight))
            return np.array([0.01, -0.02])

        def reset(self) -> None:
            self.resets += 1

    robot, lead = Robot([0.0, 0.0]), Lead()
    send = Send(robot, lead=lead)
    tick = _tick(q=np.array([0.1, 0.2]), q_cmd=np.array([0.3, 0.4]), dq_cmd=np.array([1.0, 2.0]))
    tick.ok, tick.beta = True, 0.25
    send(tick)
    np.testing.assert_allclose(robot.sent[0][0], [0.31, 0.38])     # θ_d + the lead
    assert lead.calls[0][3] == 0.75                                 # weighted by 1 - β
    np.testing.assert_array_equal(tick.q_sent, [0.3, 0.4])         # the next θ_c: θ_d
    np.testing.assert_array_equal(lead.calls[0][0], [0.1, 0.2])     # at the measured joints
    bad = _tick(q=np.array([0.1, 0.2]), q_cmd=np.array([0.3, 0.4]), dq_cmd=np.zeros(2))
    bad.ok = False                                # an unsolved tick: no lead, forgotten
    send(bad)
    np.testing.assert_array_equal(robot.sent[1][0], [0.3, 0.4])
    assert lead.resets == 1 and len(lead.calls) == 1
    send.stop(tick)                               # the safe stop: no lead either
    np.testing.assert_array_equal(robot.sent[2][0], [0.1, 0.2])
    assert lead.resets == 2


def test_record_writes_the_tick_as_one_row():
    from wbc.transport.stages import Record

    log = ControlLog()
    rec = Record(log)
    tick = _solve_tick(t=1.25, f_d=8.0, f_meas=7.5, offset_n=0.004, q_cmd=np.array([0.3, 0.4]),
                       beta=0.6, ok=False, force_status="ok", wrench=_wrench(7.0, t=1.24),
                       pairs=[_pair(0.4), _pair(0.25)])
    tick.say("something")
    rec(tick)
    rec(_solve_tick(t=1.26, pairs=(), q_cmd=np.array([0.3, 0.41])))
    a = log.arrays()
    assert a["t"].tolist() == [1.25, 1.26] and a["f_d"][0] == 8.0 and a["f_meas"][0] == 7.5
    assert a["f_raw"][0] == 7.0 and a["f_t"][0] == 1.24 and np.isnan(a["f_raw"][1])
    assert a["min_dist"].tolist() == [0.25, np.inf] and a["beta"][0] == 0.6
    assert a["ok"].tolist() == [False, True] and log.force_status[0] == "ok"
    np.testing.assert_array_equal(a["x_d"][0], tick.sample.position)
    assert a["offset_n"][0] == 0.004 and log.messages == ["t=1.25: something"]
    assert np.isnan(a["residual"]).all()          # (the ticks' default: no solve)
    tick.sample.position[0] = 9.0                 # the row is a copy
    assert a["x_d"][0][0] == 0.5 and log.x_d[0][0] == 0.5
    stopped = _tick(t=2.0)
    stopped.stop = "force sensor silent"
    stopped.say("last words")
    rec.stopped(stopped)
    assert log.stopped == "force sensor silent" and log.messages[-1] == "t=2.00: last words"
    assert len(log.t) == 2


# ------------------------------------------------------------------ partner_pace
def test_partner_pace_scales_the_pace_by_the_shear_against_the_carry_after_the_cue():
    """The F/T force (sensor frame, turned to the world by the held EE
    orientation R) against the targets' path direction slows the pace by the
    phase coupling's factor; before the cue, or with the phase already held,
    it leaves the pace alone; it says once that it slowed the carry and once
    that the pace is back."""
    from wbc.control.phase_coupling import PartnerPacing
    from wbc.transport.stages import PartnerPace

    R = pin.utils.rotate("y", np.pi / 2)           # the squeeze axis (sensor z) is the world's x
    targets = SimpleNamespace(start_time=1.0,
                              last=SimpleNamespace(velocity=np.array([0.0, 0.05, 0.0])))
    stage = PartnerPace(PartnerPacing(shear_scale=3.0, time_constant=0.0, deadband=0.0), targets,
                        0.01)

    def tick(t, fy, pace=1.0):
        w = WrenchSample(t, 0, np.array([0.0, fy, -12.0]), np.zeros(3), "ee")
        return _tick(int(t * 100), t, wrench=w, R=R, pace=pace)

    early = tick(0.5, -6.0)
    stage(early)
    assert early.pace == 1.0 and not early.messages
    held = tick(1.5, -6.0, pace=0.0)
    stage(held)
    assert held.pace == 0.0
    slow = tick(1.6, -6.0, pace=0.8)               # 6 N back along the carry
    stage(slow)
    assert slow.pace == pytest.approx(0.8 / (1.0 + 2.0 ** 2))
    assert len(slow.messages) == 1 and "holds the box back" in slow.messages[0]
    again = tick(1.61, -6.0)
    stage(again)
    assert not again.messages
    ahead = tick(1.7, +6.0)                        # the partner pushes ahead: full pace
    stage(ahead)
    assert ahead.pace == 1.0 and "caught up" in ahead.messages[0]
