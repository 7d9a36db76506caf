"""The carry control loop (wbc.transport.loop): short runs in the simulated world."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from tests.transport.conftest import clear_scenario


def _controller(world, stack, stage, obstacles=None, observers=(), **settings):
    """The loop on the teacher's stage, with the teacher's settings (sag gain 5 1/s,
    no avoidance gain) unless ``settings`` say otherwise."""
    from wbc.config.carry import TEACHING_SAG_GAIN
    from wbc.control.admittance import AdmittanceController
    from wbc.transport.loop import CarryController

    cfg = dict(start_time=world.scenario.carry.start_time, sag_gain=TEACHING_SAG_GAIN,
               avoid_sag_gain=0.0) | settings
    return CarryController(world.robot, stack, stage, cfg, admittance=AdmittanceController(),
                           obstacles=obstacles, observers=observers)


class EachTick:
    """An observer calling ``fn(ctrl, tick)`` after every tick."""

    def __init__(self, fn) -> None:
        self.fn = fn

    def run_started(self, ctrl, n):
        pass

    def tick_done(self, ctrl, tick):
        self.fn(ctrl, tick)

    def run_ended(self, ctrl):
        pass


def test_squeeze_is_ramped_in_and_reached_before_the_cue(carry_setup):
    world, stack, stage = carry_setup()
    ctrl = _controller(world, stack, stage)
    L = ctrl.run(1.0).arrays()
    f_stage = stage.threshold * stage.grip.hold
    assert L["f_d"][0] == pytest.approx(0.0, abs=1e-9)            # ramp from zero
    ramp = L["t"] < ctrl.config.grasp_ramp
    assert np.all(np.diff(L["f_d"][ramp]) >= -1e-9)
    assert L["f_d"][-1] == pytest.approx(f_stage, rel=1e-6)
    late = L["t"] > 0.7
    assert np.max(np.abs(L["f_raw"][late] - L["f_d"][late])) < 1.5   # squeezing as expected
    assert not world.truth.events.of("crush") and not world.truth.events.of("drop")
    # the F/T samples are logged with their own 50 Hz time stamps
    ts = np.unique(L["f_t"][np.isfinite(L["f_t"])])
    assert np.allclose(np.diff(ts), 0.02, atol=1e-9)
    # offset_n is the offset along the squeeze axis (the EE z axis at the grasp)
    R = stack.robot.ee_pose().rotation
    np.testing.assert_allclose(L["offset"] @ R[:, 2], L["offset_n"], atol=2e-4)


def test_target_velocity_carries_the_offset_rate(carry_setup):
    """x^_d' = x_d' + Δx' (A17): the pose task is given the offset's rate."""
    world, stack, stage = carry_setup()
    ctrl = _controller(world, stack, stage, sag_gain=0.0)
    seen = []
    orig = stack.pose.set_target

    def spy(pose, velocity=None):
        seen.append(np.array(velocity[:3]))
        return orig(pose, velocity)

    stack.pose.set_target = spy
    ctrl.run(0.3)
    R = ctrl.pipeline["sense"].rotation
    assert np.linalg.norm(ctrl.admittance.rate) > 0        # still closing in at 0.3 s
    np.testing.assert_allclose(seen[-1], R @ ctrl.admittance.rate, atol=1e-12)


def test_the_sag_integral_is_harder_while_an_obstacle_moves_the_arm(carry_setup):
    """The EE position error is fed back at ``sag_gain``, and its vertical at
    ``sag_gain + avoid_sag_gain (1 - β)``, β of the last tick (here held at 0.25:
    2 + 8 * 0.75 = 8 1/s)."""
    world, stack, stage = carry_setup()
    ctrl = _controller(world, stack, stage, sag_gain=2.0, avoid_sag_gain=8.0)
    seen = []
    orig_target, orig_step = stack.pose.set_target, stack.step

    def spy(pose, velocity=None):
        seen.append(np.array(velocity[:3]))
        return orig_target(pose, velocity)

    def step(*a, **k):
        out = orig_step(*a, **k)
        stack.last_beta = 0.25
        return out

    stack.pose.set_target, stack.step = spy, step
    L = ctrl.run(0.3).arrays()
    R = ctrl.pipeline["sense"].rotation
    sag = seen[-1] - R @ ctrl.admittance.rate         # the stage holds its start: x_d' = 0
    err = L["x_d"][-1] + L["offset"][-1] - L["ee"][-1]
    assert np.linalg.norm(err) > 1e-5
    np.testing.assert_allclose(sag, [2.0, 2.0, 8.0] * err, rtol=1e-9, atol=1e-12)


def test_silent_force_sensor_holds_the_arm_then_stops(carry_setup):
    sc = clear_scenario()
    sc.ft_sensor.dropouts = [(0.6, 5.0)]
    world, stack, stage = carry_setup(sc)
    ctrl = _controller(world, stack, stage)
    L = ctrl.run(2.0)
    assert ctrl.log.stopped is not None and "silent" in ctrl.log.stopped
    status = np.array(L.force_status)
    stale = status == "stale"
    assert stale.any()
    q_cmd = np.array(L.q_cmd)[stale]
    assert np.ptp(q_cmd, axis=0).max() < 1e-12              # held still while stale
    assert L.t[-1] < 0.6 + ctrl.admittance.stop_after + 0.05


def test_posture_reference_follows_the_arm_in_free_space(carry_setup):
    world, stack, stage = carry_setup()
    ctrl = _controller(world, stack, stage)
    L = ctrl.run(0.2).arrays()
    post = next(wt.task for lv in stack.levels for wt in lv
                if type(wt.task).__name__ == "PostureTask")
    np.testing.assert_allclose(post.reference, L["q"][-1][post.index])


def test_bad_settings_are_clear_errors(carry_setup):
    from wbc.errors import ConfigError

    world, stack, stage = carry_setup()
    for kw, word in ((dict(grasp_gain=0.0), "grasp_gain"), (dict(grasp_ramp=-1.0), "grasp_ramp"),
                     (dict(posture_reference="elsewhere"), "posture_reference"),
                     (dict(sag_gain=-1.0), "sag_gain"), (dict(integrate="both"), "integrate"),
                     (dict(grasp_release=-0.1), "grasp_release"),
                     (dict(posture_release=-1.0), "posture_release"),
                     (dict(avoid_sag_gain=-1.0), "avoid_sag_gain")):
        with pytest.raises(ConfigError, match=f"field '{word}'") as exc:
            _controller(world, stack, stage, **kw)
        assert exc.value.value == next(iter(kw.values()))
    # the stack's tasks are found by the names in the settings
    with pytest.raises(ConfigError,
                       match="field 'pose_task'.*its tasks: pose, repulsion, posture.*'hand'"):
        _controller(world, stack, stage, pose_task="hand")
    with pytest.raises(ConfigError, match="field 'posture_task'.*got 'recovery'"):
        _controller(world, stack, stage, posture_task="recovery")
    _controller(world, stack, stage, posture_task="recovery", posture_reference="model")
    with pytest.raises(TypeError, match="speed_scale"):
        _controller(world, stack, stage, obstacles=type("NoScale", (), {
            "pairs": lambda self, t, q: ()})())


def test_the_pose_task_is_found_by_its_name_not_its_type(carry_setup):
    """pose_task names the task the DMP drives, among several pose tasks."""
    from wbc.errors import ConfigError
    from wbc.stack import Stack
    from wbc.tasks import PoseTask

    world, stack, stage = carry_setup()
    start = stack.robot.ee_pose().translation.copy()
    hand = PoseTask(stack.robot, gain=5.0, name="hand")
    decoy = PoseTask(stack.robot, frame="right_lower_forearm", gain=0.0, name="pose")
    two = Stack(stack.robot, [[hand], *stack.levels[1:], [decoy]], stack.limits, dt=stack.dt,
                blend="repulsion")
    _controller(world, two, stage, pose_task="hand").run(0.1)
    assert np.linalg.norm(hand.target.translation - start) < 0.02       # the DMP's target
    assert np.linalg.norm(decoy.target.translation - start) > 0.1       # its own (the forearm)
    with pytest.raises(ConfigError, match="field 'pose_task'.*'repulsion'"):
        _controller(world, two, stage, pose_task="repulsion")   # found, but not a pose


def test_padded_obstacles_shrink_every_distance():
    from wbc.robot.capsules import ClosestPair
    from wbc.transport.sources import PaddedObstacles

    class Src:
        speed_scale = 0.5

        def pairs(self, t, q):
            return [ClosestPair("l", 3, np.zeros(3), np.array([0.2, 0, 0]), 0.2,
                                np.array([-1.0, 0, 0]))]

    p = PaddedObstacles(Src(), 0.05).pairs(0.0, np.zeros(7))[0]
    assert p.distance == pytest.approx(0.15)
    np.testing.assert_allclose(p.p_obstacle, [0.15, 0, 0])
    np.testing.assert_allclose(np.linalg.norm(p.p_robot - p.p_obstacle), p.distance)
    assert PaddedObstacles(Src(), 0.05).speed_scale == 0.5


def _elbow_source(stack, until, offset=(0.0, 0.25, 0.0)):
    """An obstacle 25 cm from the initial elbow until ``until`` s, then none."""
    robot = stack.robot
    elbow = robot.frame_pose(robot.frame_id("right_lower_elbow")).translation.copy()

    class Src:
        speed_scale = 1.0

        def pairs(self, t, q):
            if t >= until:
                return ()
            robot.update(q)
            return robot.capsules.closest_pairs((elbow + np.asarray(offset))[None],
                                                max_distance=0.5)

    return Src()


@pytest.mark.parametrize("release", [0.5, 0.0])
def test_posture_reference_is_released_smoothly_when_the_obstacle_goes(carry_setup, release):
    """While an obstacle is within L_max the posture reference is held; when it
    goes, the reference is released towards the measured posture by dt/τ a tick
    (τ = ``posture_release``), not snapped to it (the snap, ``posture_release=0``,
    ended the recovery's motion within a tick: a squeeze transient)."""
    world, stack, stage = carry_setup()
    stack.robot.update(world.robot.joint_state().q)
    post = next(wt.task for lv in stack.levels for wt in lv
                if type(wt.task).__name__ == "PostureTask")
    gaps, refs = [], []

    def on_tick(ctrl, tick):
        if tick.k == 20:                   # obstacle near: make the held reference differ
            post.reference = post.reference + 0.05
        q = ctrl.log.q[-1]
        refs.append(post.reference.copy())
        gaps.append(float(np.max(np.abs(post.reference - q[post.index]))))

    ctrl = _controller(world, stack, stage, posture_release=release,
                       obstacles=_elbow_source(stack, until=0.3), observers=[EachTick(on_tick)])
    L = ctrl.run(0.5).arrays()
    free = np.flatnonzero(L["beta"] >= 1.0)
    first = free[free > 20][0]             # the first tick with the obstacle gone
    assert np.all(L["beta"][1:first] < 1.0)
    before = gaps[first - 1]
    assert before > 0.03                   # held while the obstacle was near
    if release > 0:
        # one tick later the reference has moved by dt/τ of the gap, no more
        step = np.max(np.abs(refs[first + 1] - refs[first]))
        assert step <= before * ctrl.dt / release + 2e-3
        assert gaps[first + 1] > 0.5 * before
        assert np.all(np.diff(gaps[first + 1:]) < 1e-3)   # then shrinks steadily
        assert gaps[-1] < 0.7 * before
    else:
        assert gaps[first + 1] < 1e-9      # the snap: tracking at once


def test_a_hold_still_tick_is_reported_to_the_limits(carry_setup):
    """When the loop holds the arm itself (a stale sensor, a stale camera), the
    acceleration limit's previous command is what it sent: with the limit, a
    stop decelerating by a_max dt a tick (issue 16: it jumped from 0.3 rad/s
    to 0, 7.5 x a_max), then 0."""
    from wbc.limits import JointAccelerationLimit

    world, stack, stage = carry_setup()
    acc = JointAccelerationLimit(stack.robot, 4.0)
    stack.limits.append(acc)

    class Stale:
        speed_scale = 0.0

        def pairs(self, t, q):
            return ()

    ctrl = _controller(world, stack, stage, obstacles=Stale())
    acc.command_sent(np.full(stack.robot.nv, 0.3))
    ctrl.run(0.03)
    ticks = round(0.03 / stack.dt)
    np.testing.assert_allclose(np.abs(acc.previous), max(0.3 - 4.0 * stack.dt * ticks, 0.0),
                               atol=1e-12)
    ctrl.run(0.1)
    np.testing.assert_array_equal(acc.previous, 0.0)


# --------------------------------------------- the controller on a kinematic robot
class KinematicRobot:
    """A robot that is where it was commanded (q <- θ_d), with a steady 6 N F/T
    sample every 0.02 s; no world."""

    def __init__(self, model) -> None:
        from wbc.interface import JointState, WrenchSample

        self._js, self._ws = JointState, WrenchSample
        self.joint_names = tuple(model.joint_names)
        self.ft_frame = "right_gripper"
        self.q = model.q_ref.copy()
        self.t = 0.0
        self.sent = []
        self.clock = self
        #: N, a force added to the sample (sensor frame)
        self.extra = np.zeros(3)

    def now(self):
        return self.t

    def sleep_until(self, t):
        self.t = t

    def joint_state(self):
        return self._js(self.t, self.q.copy(), np.zeros_like(self.q), self.joint_names)

    def wrench(self):
        k = int(self.t / 0.02 + 1e-9)
        return self._ws(0.02 * k, k, np.array([0.0, 0.0, -6.0]) + self.extra, np.zeros(3),
                        self.ft_frame)

    def depth_frame(self):
        return None

    def command(self, q, dq=None):
        self.sent.append(np.array(q))
        self.q = np.array(q, dtype=float)


class Events:
    """An observer writing down what it is told."""

    def __init__(self) -> None:
        self.events = []

    def run_started(self, ctrl, n):
        self.events.append(("start", n))

    def tick_done(self, ctrl, tick):
        assert ctrl.log.t[-1] == tick.t          # told after the tick's row is logged
        self.events.append(("tick", tick.k))

    def run_ended(self, ctrl):
        self.events.append(("end", len(ctrl.log.t)))


@pytest.fixture()
def kinematic(root):
    """``make(**settings) -> (robot, controller, teacher stage)`` on the paper's stack."""
    from wbc.control.admittance import AdmittanceController
    from wbc.stack import load_stack
    from wbc.transport.loop import CarryController
    from wbc.transport.teach import TeacherStage, TeacherStyle

    def make(**settings):
        stack = load_stack(root / "tasks" / "avoid.yaml")
        robot = KinematicRobot(stack.robot)
        stack.robot.update(robot.q)
        stage = TeacherStage(stack.robot.ee_pose().translation.copy(), np.array([0.0, 0.2, 0.0]),
                             2.0, 5.0, TeacherStyle(1.0, 0.0, np.zeros(3), 1.0))
        ctrl = CarryController(robot, stack, stage, settings,
                               admittance=AdmittanceController())
        return robot, ctrl, stage

    return make


def test_observers_are_told_of_each_run_and_tick_and_nothing_is_wrapped(kinematic):
    from wbc.transport.loop import CarryController

    robot, ctrl, _ = kinematic()
    obs = ctrl.observe(Events())
    assert ctrl.pipeline.names == ("sense", "servo", "obstacles", "separation", "partner_pace",
                                   "targets", "force", "load", "lift", "stack", "guard",
                                   "command", "log")
    ctrl.run(0.05)
    ctrl.run(0.02)
    assert obs.events == [("start", 5), *[("tick", k) for k in range(5)], ("end", 5),
                          ("start", 2), ("tick", 0), ("tick", 1), ("end", 7)]
    assert len(robot.sent) == 7 and ctrl.log.t[-1] == pytest.approx(0.06)
    assert "run" not in ctrl.__dict__ and CarryController.run.__qualname__ == "CarryController.run"
    with pytest.raises(TypeError, match="not a LoopObserver"):
        ctrl.observe(lambda ctrl, tick: None)


def test_a_stage_inserted_by_name_sees_and_changes_what_the_later_stages_use(kinematic):
    """A stage after ``obstacles`` halves the pace: the stage's phase advances at
    dt/2 a tick; one before ``stack`` asks for a hold: the arm is held at θ_c."""
    robot, ctrl, stage = kinematic(start_time=0.0)
    seen = []

    class Slow:
        name = "slow"

        def __call__(self, tick):
            seen.append(len(tick.pairs) == 0 and tick.pace == 1.0 and tick.sample is None)
            tick.pace *= 0.5

    class Hold:
        name = "hold"

        def __call__(self, tick):
            if tick.k >= 3:
                tick.hold = "a test"

    ctrl.pipeline.insert(Slow(), after="obstacles")
    ctrl.pipeline.insert(Hold(), before="stack")
    t0 = stage.t
    ctrl.run(0.05)
    assert all(seen) and len(seen) == 5
    assert stage.t - t0 == pytest.approx(5 * 0.5 * ctrl.dt)
    q_cmd = np.array(ctrl.log.q_cmd)
    assert np.abs(q_cmd[2] - q_cmd[1]).max() > 0              # moving before the hold
    np.testing.assert_array_equal(q_cmd[3], q_cmd[2])          # held at θ_c
    np.testing.assert_array_equal(q_cmd[4], q_cmd[2])


def test_a_stage_that_stops_the_run_leaves_the_arm_at_the_measured_joints(kinematic):
    robot, ctrl, _ = kinematic()
    obs = ctrl.observe(Events())

    class Stop:
        name = "stop"

        def __call__(self, tick):
            if tick.k == 3:
                tick.say("stopping")
                tick.stop = "a test stop"

    ctrl.pipeline.insert(Stop(), after="force")
    q_before = None

    def remember(ctrl_, tick):
        nonlocal q_before
        q_before = robot.q.copy()

    ctrl.observe(EachTick(remember))
    log = ctrl.run(0.1)
    assert log.stopped == "a test stop" and len(log.t) == 3
    assert log.messages[-1] == "t=0.03: stopping"
    assert len(robot.sent) == 4                          # 3 ticks, then the safe stop
    np.testing.assert_array_equal(robot.sent[-1], q_before)   # the joints it measured
    assert obs.events[-1] == ("end", 3) and ("tick", 3) not in obs.events


def test_the_lift_stage_runs_after_the_force_stages_and_moves_the_target_up(kinematic):
    """``lift: {enabled: true}`` (wbc/transport/lift.py): a stage ``lift`` after the
    force stages.  The kinematic robot's F/T sample is steady and says the pad
    pushes down on the box (world z), so from 0.5 s before the cue the vertical
    offset rises (its reference is 0 N): the run's offset is the same run's
    without the stage plus ``(0, 0, Δz)`` of the stage, and the EE, commanded to
    ``x_d + offset``, is that much higher.  Off (the default): no stage."""
    robot, ctrl, _ = kinematic(lift={"enabled": True})
    assert ctrl.pipeline.names == ("sense", "servo", "obstacles", "separation", "partner_pace",
                                   "targets", "force", "load", "lift", "stack", "guard",
                                   "command", "log")
    assert ctrl.pipeline["lift"].vertical_force(SimpleNamespace(
        R=ctrl.model.ee_pose().rotation, wrench=robot.wrench())) < -1.0   # pushing down
    log = ctrl.run(0.9).arrays()
    robot2, ctrl2, _ = kinematic(lift={"enabled": False})
    assert "lift" not in ctrl2.pipeline.names
    log2 = ctrl2.run(0.9).arrays()
    t = log["t"]
    d = log["offset"] - log2["offset"]
    np.testing.assert_allclose(d[:, :2], 0.0, atol=1e-12)
    assert np.all(d[t < 0.5 - 1e-9, 2] == 0.0)
    assert d[-1, 2] == pytest.approx(ctrl.pipeline["lift"].z, abs=1e-12)
    assert d[-1, 2] > 1e-3                                 # up by more than a mm by 0.9 s
    assert np.all(np.diff(d[t >= 0.5, 2]) >= -1e-9)       # rising steadily: no ringing
    rise = log["ee"][-1, 2] - log2["ee"][-1, 2]
    assert rise == pytest.approx(d[-1, 2], abs=0.3e-3)    # the arm follows the offset


def test_the_partner_pace_slows_the_phase_while_the_box_is_held_back(kinematic):
    """A steady 5 N on the pad against the carry (world -y, the teacher stage's
    direction) from the F/T: after the cue the pace settles on
    1 / (1 + ((e - 1.5) / 3)^2), e the part of it along the path's direction across the
    squeeze axis (wbc/control/phase_coupling.py), and the DMP target has
    gone that much less far; without the stage (``pacing: {enabled: false}``)
    the same run keeps full pace."""
    robot, ctrl, stage = kinematic()
    names = ctrl.pipeline.names
    assert names.index("partner_pace") == names.index("targets") - 1
    R = ctrl.model.ee_pose().rotation
    robot.extra = R.T @ np.array([0.0, -5.0, 0.0])
    log = ctrl.run(2.5).arrays()
    robot2, ctrl2, _ = kinematic(pacing={"enabled": False})
    assert "partner_pace" not in ctrl2.pipeline.names
    robot2.extra = robot.extra
    log2 = ctrl2.run(2.5).arrays()
    t, cue = log["t"], ctrl.config.start_time
    # (the sample in the world, against the path's part across the squeeze axis
    # R[:, 2]: PartnerPacing.shear_against, checked on its closed form in
    # tests/control/test_phase_coupling.py)
    from wbc.control.phase_coupling import PartnerPacing

    e = PartnerPacing.shear_against(R @ (np.array([0.0, 0.0, -6.0]) + robot.extra),
                                    np.array([0.0, 1.0, 0.0]), R[:, 2])
    assert e > ctrl.config.pacing.deadband + 2.0
    settled = t >= cue + 1.2                    # ten of the filter's 0.1 s time constants
    band = ctrl.config.pacing.deadband
    np.testing.assert_allclose(log["pace"][settled], 1.0 / (1.0 + ((e - band) / 3.0) ** 2),
                               rtol=1e-4)
    assert np.all(log2["pace"] == 1.0) and np.all(log["pace"][t < cue] == 1.0)
    gone = log["x_d"][-1, 1] - log["x_d"][0, 1]
    gone2 = log2["x_d"][-1, 1] - log2["x_d"][0, 1]
    assert 0.0 < gone < 0.5 * gone2
    assert any("holds the box back" in m for m in ctrl.log.messages)
