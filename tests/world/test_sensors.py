"""F/T sensor at the EE pad: 50 Hz samples, noise and bias added by us."""

from __future__ import annotations

import numpy as np
import pytest

LIFT = {"start_time": 0.3, "duration": 1.0, "displacement": [0.0, 0.0, 0.08]}


def held_world(make_world, tracker, ft: dict, factor: float = 1.8):
    """The box squeezed and lifted, then held still from 1.6 s."""
    world = make_world(partner={"ideal": True, "params": {"grip_margin": factor - 1}},
                       carry=LIFT, ft_sensor=ft)
    tr = tracker(world, LIFT["displacement"], LIFT["start_time"], LIFT["duration"])
    tr.run(1.6)
    return world, tr


def collect(world, tr, until: float) -> tuple[list, list]:
    samples, truth = [], []
    last = [world.robot.wrench().seq]

    def each(t: float) -> None:
        w = world.robot.wrench()
        if w.seq != last[0]:
            last[0] = w.seq
            samples.append(w)
            truth.append(world.truth.squeeze().pad)

    tr.run(until, each=each)
    return samples, truth


def test_sensed_squeeze_matches_the_applied_one_at_rest(make_world, tracker):
    sigma = 0.1
    world, tr = held_world(make_world, tracker, {"force_noise": sigma,
                                                 "force_bias": [0, 0, 0],
                                                 "torque_bias": [0, 0, 0]})
    samples, truth = collect(world, tr, 3.6)
    assert len(samples) == pytest.approx(100, abs=1)
    sensed = np.array([s.squeeze for s in samples])
    applied = np.array(truth)
    n = len(sensed)
    # the partner's push, the true pad force and the sensed squeeze agree
    assert np.mean(applied) == pytest.approx(1.8 * world.truth.slip_threshold, rel=0.05)
    assert abs(np.mean(sensed - applied)) < 4 * sigma / np.sqrt(n)
    assert np.std(sensed - applied) == pytest.approx(sigma, rel=0.3)
    assert world.truth.partner_push().applied == pytest.approx(np.mean(applied), rel=0.05)
    # the other axes see only noise (and the box's weight share, held by friction, in x/y)
    f = np.array([s.force for s in samples])
    tangential = np.linalg.norm(f[:, :2].mean(axis=0))
    assert tangential == pytest.approx(0.5 * 9.81, rel=0.25)


def test_samples_are_taken_at_50_hz_in_the_pad_frame(make_world):
    world = make_world()
    robot = world.robot
    seen = []
    for k in range(1, 51):
        robot.clock.sleep_until(k * 0.01)
        seen.append(robot.wrench())
    ts = sorted({s.t for s in seen})
    assert np.allclose(np.diff(ts), 0.02)
    assert seen[-1].seq == 25 and seen[-1].frame == "right_gripper" == robot.ft_frame
    # squeezing gives a negative f_z: the box pushes back on the pad
    assert seen[-1].force[2] < -5.0 and seen[-1].squeeze > 5.0


def test_bias_is_added_and_drawn_from_the_seed(make_world):
    # a point sample (no anti-aliasing window), to compare with the wrench at its step
    world = make_world(ft_sensor={"force_noise": 0.0, "torque_noise": 0.0, "averaging": 0.0,
                                  "force_bias": [0.3, -0.2, 0.5], "torque_bias": [0, 0, 0.01]})
    world.robot.clock.sleep_until(0.1)
    s = world.robot.wrench()
    world.forward()
    assert np.allclose(s.force - world.ft.true_wrench()[0], [0.3, -0.2, 0.5], atol=1e-9)
    a = make_world(seed=3).ft.force_bias
    b = make_world(seed=3).ft.force_bias
    c = make_world(seed=4).ft.force_bias
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.all(np.abs(a) <= 0.5)


def test_no_contact_reads_zero_whatever_the_pad_orientation(make_world):
    world = make_world(partner={"grasp_time": 100.0}, box={"placement": {"pos": [0.3, 0.9, 0.1]}},
                       ft_sensor={"force_noise": 0.0, "torque_noise": 0.0,
                                  "force_bias": [0, 0, 0], "torque_bias": [0, 0, 0]})
    robot = world.robot
    q = robot.joint_state().q.copy()
    q[5] += 0.6                                     # tilt the wrist: the pad's weight turns
    robot.command(q)
    robot.clock.sleep_until(1.5)
    s = robot.wrench()
    assert np.linalg.norm(s.force) < 0.02 and np.linalg.norm(s.torque) < 0.002


def test_a_sensor_dropout_leaves_the_last_sample_stale(make_world):
    world = make_world(ft_sensor={"dropouts": [[0.2, 0.5]]})
    robot = world.robot
    robot.clock.sleep_until(0.19)
    before = robot.wrench()
    robot.clock.sleep_until(0.45)
    assert robot.wrench() is before                  # stale: same sample, old timestamp
    robot.clock.sleep_until(0.55)
    assert robot.wrench().t == pytest.approx(0.54) and robot.wrench().seq == before.seq + 3


def _every_step(world, until: float) -> tuple[np.ndarray, list]:
    """Step the world one physics step at a time up to ``until`` (s): the true
    wrench of every state (N, pad frame) and every new sample."""
    dt, robot = world.dt, world.robot
    truth, samples, last = [], [], None
    for k in range(int(round(until / dt)) + 1):
        world.step_until(k * dt)
        world.forward()
        truth.append(world.ft.true_wrench()[0].copy())
        w = robot.wrench()
        if w is not None and w.seq != last:
            last = w.seq
            samples.append((k, w))
    return np.array(truth), samples


@pytest.mark.parametrize("averaging, n", [(0.01, 5), (0.0, 1)])
def test_each_sample_is_the_mean_over_its_anti_aliasing_window(make_world, averaging, n):
    world = make_world(ft_sensor={"averaging": averaging, "force_noise": 0.0,
                                  "force_bias": [0, 0, 0], "torque_bias": [0, 0, 0]})
    truth, samples = _every_step(world, 0.6)       # the squeeze builds up: the wrench moves
    assert [k for k, _ in samples] == list(range(0, len(truth), 10))   # 50 Hz at 2 ms
    moved = 0
    for k, w in samples[1:]:
        expected = truth[k - n + 1:k + 1].mean(axis=0)
        np.testing.assert_allclose(w.force, expected, atol=1e-9)
        moved += np.abs(truth[k] - expected).max() > 1e-3
    if n > 1:
        assert moved > len(samples) // 2   # the window's mean is not the last step's value


def test_an_averaging_window_longer_than_the_sample_period_is_an_error(default_dict):
    from wbc.errors import ConfigError
    from wbc.world.scenario import scenario_from_dict

    data = dict(default_dict)
    data["ft_sensor"] = {**data.get("ft_sensor", {}), "averaging": 0.05}
    with pytest.raises(ConfigError) as e:
        scenario_from_dict(data, source="test.yaml")
    assert e.value.field == "ft_sensor" and "0.05" in str(e.value) and "0.02" in str(e.value)
