"""Baxter-like position servos: track a slow target within the documented lag."""

from __future__ import annotations

import numpy as np
import pytest

FREE = {"partner": {"grasp_time": 100.0}, "box": {"placement": {"pos": [0.3, 0.9, 0.1]}}}


def ramp_run(world, j: int, v: float, ff: bool, T: float = 1.5):
    """Ramp joint ``j`` at ``v`` rad/s from 0.2 s; returns times, targets, angles."""
    robot = world.robot
    q0 = robot.joint_state().q.copy()
    ts, qd, qm = [], [], []
    dt = 0.01
    t = 0.0
    while t < T - 1e-9:
        q = q0.copy()
        q[j] += v * max(t - 0.2, 0.0)
        dq = np.zeros_like(q)
        dq[j] = v if t >= 0.2 else 0.0
        robot.command(q, dq if ff else None)
        t += dt
        robot.clock.sleep_until(t)
        ts.append(t)
        qd.append(q[j])
        qm.append(world.truth.joint_positions()[j])
    return np.array(ts), np.array(qd), np.array(qm)


@pytest.mark.parametrize("joint", ["right_s1", "right_e1", "right_w1"])
def test_slow_ramp_lags_by_the_documented_lag(make_world, joint):
    world = make_world(**FREE)
    j = world.robot.joint_names.index(joint)
    lag = world.servo.lag()[j]
    v = 0.1
    ts, qd, qm = ramp_run(world, j, v, ff=False)
    steady = ts > 0.2 + 6 * lag + 0.2
    # qd[k] was sent at ts[k] - dt and held for dt: the target at ts[k] is
    # qd[k] + v dt, half a hold ahead of the held command on average
    dt = 0.01
    measured = np.mean(qd[steady] + v * dt - qm[steady]) / v
    assert measured == pytest.approx(lag + dt / 2, rel=0.1)
    # and it tracks the (continuous) target delayed by the lag closely
    target = np.interp(ts[steady] - lag - dt / 2, ts - dt, qd)
    assert np.max(np.abs(target - qm[steady])) < 0.1 * v * lag + 2e-4


def test_velocity_feed_forward_removes_the_lag(make_world):
    world = make_world(**FREE)
    j = world.robot.joint_names.index("right_s1")
    v = 0.1
    ts, qd, qm = ramp_run(world, j, v, ff=True)
    steady = ts > 1.0
    err = np.abs(qd[steady] - qm[steady])
    # left: the 4 ms transport delay and the 10 ms command hold
    assert np.max(err) < v * (0.004 + 0.010) + 5e-4
    assert np.max(err) < 0.3 * v * world.servo.lag()[j]


def test_gravity_is_compensated_and_torques_are_limited(make_world):
    world = make_world(**FREE)
    robot = world.robot
    q0 = robot.joint_state().q.copy()
    robot.clock.sleep_until(0.5)
    assert np.max(np.abs(world.truth.joint_positions() - q0)) < 1e-4   # holds its pose
    # a big step with a velocity feed-forward: the torques saturate at the URDF limits
    q = q0.copy()
    q[1] -= 0.8
    q[3] += 0.8
    dq = np.zeros(7)
    dq[1], dq[3] = -1.5, 1.5
    peak = np.zeros(7)
    for k in range(1, 40):
        robot.command(q, dq)
        robot.clock.sleep_until(0.5 + 0.005 * k)
        peak = np.maximum(peak, np.abs(world.data.qfrc_actuator[world.servo.vadr]))
    effort = np.array([50, 50, 50, 50, 15, 15, 15.0])
    assert np.all(peak <= effort + 1e-6)
    assert peak[1] == pytest.approx(50.0)


def test_commands_are_clipped_delayed_and_checked(make_world):
    world = make_world(**FREE)
    robot, servo = world.robot, world.servo
    q = robot.joint_state().q.copy()
    with pytest.raises(ValueError):
        robot.command(np.r_[q[:6], np.nan])
    with pytest.raises(ValueError):
        robot.command(q[:6])
    far = q.copy()
    far[0] = 10.0
    robot.command(far)
    robot.clock.sleep_until(0.002)
    assert servo.q_cmd[0] == pytest.approx(q[0])          # not yet: 4 ms transport delay
    robot.clock.sleep_until(0.004)
    assert servo.q_cmd[0] == pytest.approx(servo.q_max[0])  # clipped to the joint limit
    # the set-point moves at most at the velocity limit
    robot.clock.sleep_until(0.104)
    assert servo.q_sp[0] - q[0] == pytest.approx(0.1 * servo.v_max[0], rel=0.05)


def test_silence_trips_the_command_timeout(make_world):
    world = make_world(**FREE)
    robot = world.robot
    q = robot.joint_state().q.copy()
    dq = np.zeros(7)
    dq[0] = 0.2
    robot.command(q, dq)
    robot.clock.sleep_until(0.5)
    ev = world.truth.events.first("command_timeout")
    assert ev is not None and ev.time == pytest.approx(0.204, abs=0.005)
    assert np.all(world.servo.dq_ff == 0.0)
