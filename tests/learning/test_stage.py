"""The stage primitive: Move / Carry on one phase, step, pause/resume, generalisation."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.learning import (
    FusionConfig,
    LearnConfig,
    StagePrimitive,
    StageSample,
    learn_carry,
    learn_move,
)
from wbc.learning import orientation as so3

CFG = LearnConfig(fusion=FusionConfig(n_components=8))


@pytest.fixture(scope="module")
def carry(demos4) -> StagePrimitive:
    # the transport issue's one call: tuples (t, xyz, quat, force) straight from a recorder
    return learn_carry([(d.t, d.position, d.quaternion, d.force) for d in demos4], CFG)


@pytest.fixture(scope="module")
def move(demos4) -> StagePrimitive:
    return learn_move(demos4, CFG)


def _angle(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    return 2 * np.arccos(np.clip(np.abs(np.sum(q1 * q2, axis=-1)), 0.0, 1.0))


def test_learn_carry_in_one_call(carry: StagePrimitive, demos4) -> None:
    assert carry.kind == "carry"
    assert carry.position.n_dims == 3 and carry.force.n_dims == 1
    assert (carry.force.N, carry.force.M) == (25.0, 156.25)
    assert (carry.position.D, carry.position.K) == (25.0, 156.25)
    assert carry.position.n_basis == 40 and carry.force.n_basis == 40
    assert carry.duration == pytest.approx(np.mean([d.duration for d in demos4]))
    assert carry.fusion is not None and carry.fusion.n_components == 8
    q_mean = so3.mean(np.vstack([d.quaternion for d in demos4]))
    assert _angle(carry.task.orientation, q_mean) < 1e-9


def test_rollout_reproduces_the_fused_demonstrations(carry: StagePrimitive) -> None:
    f = carry.fusion
    traj = carry.rollout(dt=carry.duration / (f.u.size - 1))
    got = np.column_stack([traj.position, traj.force])
    rng = np.ptp(f.mean, axis=0)
    rms = np.sqrt(np.mean((got - f.mean) ** 2, axis=0)) / rng
    assert np.all(rms < 0.01), rms
    assert traj.quaternion.shape == (traj.t.size, 4)
    assert np.all(traj.angular_velocity == 0.0)
    settled = carry.rollout(0.01, t_end=1.5 * carry.duration)
    end = np.r_[settled.position[-1], settled.force[-1]]
    assert np.all(np.abs(end - f.mean[-1]) < 1e-3 * rng)


def test_step_returns_the_rollout_tick_by_tick(carry: StagePrimitive) -> None:
    carry.reset()
    traj = carry.rollout(0.01, t_end=1.2 * carry.duration)
    samples = [carry.step(0.01) for _ in range(traj.t.size - 1)]
    s = samples[10]
    assert isinstance(s, StageSample)
    assert s.position.shape == (3,) and s.velocity.shape == (3,) and s.acceleration.shape == (3,)
    assert isinstance(s.force, float) and isinstance(s.force_rate, float)
    assert s.quaternion.shape == (4,) and not s.quaternion.flags.writeable
    assert samples[0].position is not samples[1].position  # fresh arrays every tick
    np.testing.assert_allclose([x.position for x in samples], traj.position[1:], atol=1e-9)
    np.testing.assert_allclose([x.velocity for x in samples], traj.velocity[1:], atol=1e-8)
    np.testing.assert_allclose([x.acceleration for x in samples], traj.acceleration[1:],
                               atol=1e-6)
    np.testing.assert_allclose([x.force for x in samples], traj.force[1:], atol=1e-8)
    np.testing.assert_allclose([x.force_rate for x in samples], traj.force_rate[1:], atol=1e-7)
    assert not samples[int(0.9 * carry.duration / 0.01)].finished
    assert samples[-1].finished and carry.finished
    assert samples[-1].t == pytest.approx(traj.t[-1])


def test_pause_and_resume_keep_force_and_motion_in_phase(carry: StagePrimitive) -> None:
    """The partner stops: every DMP stops at one phase and resumes from it."""
    carry.reset()
    ref = carry.rollout(0.001, t_end=1.5 * carry.duration)

    def off_curve(samples: list[StageSample]) -> tuple[float, float]:
        p_err, f_err = [], []
        for s in samples:
            tp = s.progress * carry.duration  # phase time: where the unpaused run would be
            want = np.array([np.interp(tp, ref.t, ref.position[:, j]) for j in range(3)])
            p_err.append(np.abs(s.position - want).max())
            f_err.append(abs(s.force - np.interp(tp, ref.t, ref.force)))
        return max(p_err), max(f_err)

    # baseline: how far 10 ms ticks are from the 1 ms rollout without any pause
    base_p, base_f = off_curve([carry.step(0.01) for _ in range(int(1.4 * carry.duration / 0.01))])
    carry.reset()
    log = []
    for k in range(int(1.4 * carry.duration / 0.01) + 150):
        if k == 120:
            carry.pause(ramp=0.25)
            assert carry.paused
        if k == 220:
            carry.resume(ramp=0.25)
        log.append(carry.step(0.01))
    stopped = [s for s in log[150:220]]
    assert all(s.speed == 0.0 for s in stopped)
    assert len({s.progress for s in stopped}) == 1  # the phase holds ...
    assert all(np.all(s.velocity == 0.0) and s.force_rate == 0.0 for s in stopped)
    assert log[-1].speed == 1.0 and not carry.paused
    # ... so position and force stay on the unpaused curve at the same phase, together
    # (one tick of phase lag between them would put them ~0.1 N and ~2 mm off)
    p_err, f_err = off_curve(log)
    assert p_err < 3.0 * base_p + 1e-9 and p_err < 1e-4 * np.ptp(ref.position)
    assert f_err < 3.0 * base_f + 1e-9 and f_err < 5e-4 * np.ptp(ref.force)
    # the stage took the pause's length longer (0.75 s stopped + two half-ramps)
    assert log[-1].progress * carry.duration == pytest.approx(len(log) * 0.01 - 1.0, abs=1e-9)


def test_slowing_down_keeps_the_velocity_continuous(carry: StagePrimitive) -> None:
    carry.reset()
    samples = [carry.step(0.01) for _ in range(100)]
    carry.pause(ramp=0.3)
    samples += [carry.step(0.01) for _ in range(40)]
    v = np.array([s.velocity for s in samples])
    a = np.array([s.acceleration for s in samples])
    # the reported acceleration is the derivative of the reported velocity, through the ramp
    dv = np.diff(v, axis=0) / 0.01
    np.testing.assert_allclose(dv[95:135], 0.5 * (a[96:136] + a[95:135]), atol=5e-3)
    # and no jump: the velocity changes no faster while stopping than while running
    assert np.abs(dv[100:]).max() < 1.5 * np.abs(dv[:100]).max()
    assert np.all(v[-1] == 0.0)


def test_generalisation_new_start_goal_force_and_duration(carry: StagePrimitive) -> None:
    learned = carry.learned_task
    base = carry.rollout(0.01, t_end=1.5 * learned.duration)
    new_start = learned.start + [0.02, -0.01, 0.0]
    new_goal = learned.goal + [0.03, 0.02, -0.01]
    carry.reset(start=new_start, goal=new_goal, force_start=learned.force_start + 8.0,
                force_goal=learned.force_goal + 8.0, duration=1.25 * learned.duration)
    try:
        assert carry.duration == pytest.approx(1.25 * learned.duration)
        gen = carry.rollout(0.0125, t_end=1.5 * carry.duration)  # same number of ticks
        np.testing.assert_allclose(gen.position[0], new_start)
        assert np.allclose(gen.position[-1], new_goal, atol=5e-4)
        assert gen.force[-1] == pytest.approx(learned.force_goal + 8.0, abs=0.01)
        # the force profile is shifted by the heavier box's 8 N, same shape
        np.testing.assert_allclose(gen.force, base.force + 8.0, atol=1e-6)
        for j in range(3):  # the path keeps its shape (normalised paths correlate)
            assert np.corrcoef(base.position[:, j], gen.position[:, j])[0, 1] > 0.99
        # a new duration alone scales time: same path at t * 1.25, velocities / 1.25
        carry.reset(learned, duration=1.25 * learned.duration)
        slow = carry.rollout(0.0125, t_end=1.5 * carry.duration)
        np.testing.assert_allclose(slow.position, base.position, atol=1e-12)
        np.testing.assert_allclose(slow.velocity, base.velocity / 1.25, atol=1e-10)
        np.testing.assert_allclose(slow.force, base.force, atol=1e-10)
    finally:
        carry.reset(carry.learned_task)
    np.testing.assert_allclose(carry.rollout(0.01, t_end=1.5 * learned.duration).position,
                               base.position, atol=1e-12)


def test_move_stage_plans_orientation_on_so3(move: StagePrimitive, refs) -> None:
    assert move.kind == "move" and move.orientation is not None and move.force is None
    traj = move.rollout(0.01, t_end=1.3 * move.duration)
    np.testing.assert_allclose(np.linalg.norm(traj.quaternion, axis=1), 1.0, atol=1e-14)
    # the orientation path follows the demonstrated one (noise ~0.3 deg)
    q_true = refs.orientation_truth(np.clip(traj.t / move.duration, 0.0, 1.0))
    assert _angle(traj.quaternion, q_true).max() < np.radians(1.5)
    # angular velocity is the derivative of the quaternion path (world frame)
    rot = so3.to_matrix(traj.quaternion)
    skew = np.einsum("nij,nkj->nik", np.gradient(rot, 0.01, axis=0), rot)
    w_num = np.column_stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]])
    np.testing.assert_allclose(traj.angular_velocity[2:-2], w_num[2:-2], atol=2e-3)
    # step agrees with the rollout
    move.reset()
    samples = [move.step(0.01) for _ in range(traj.t.size - 1)]
    np.testing.assert_allclose([s.quaternion for s in samples], traj.quaternion[1:], atol=1e-9)
    np.testing.assert_allclose([s.angular_velocity for s in samples],
                               traj.angular_velocity[1:], atol=1e-8)
    assert samples[5].force is None


def test_move_stage_generalises_to_a_new_goal_pose(move: StagePrimitive) -> None:
    learned = move.learned_task
    q_goal = so3.multiply(learned.goal_orientation, so3.exp([0.0, 0.0, np.radians(25.0)]))
    q_start = so3.multiply(learned.start_orientation, so3.exp([np.radians(10.0), 0.0, 0.0]))
    try:
        move.reset(goal=learned.goal + [0.05, 0.05, 0.0], start_orientation=q_start,
                   goal_orientation=q_goal)
        traj = move.rollout(0.01, t_end=1.5 * move.duration)
        assert _angle(traj.quaternion[0], q_start) < 1e-12
        assert _angle(traj.quaternion[-1], q_goal) < 1e-3
        np.testing.assert_allclose(traj.position[-1], learned.goal + [0.05, 0.05, 0.0],
                                   atol=5e-4)
    finally:
        move.reset(learned)


def test_position_only_move_and_input_errors(demos4) -> None:
    demos = [(d.t, d.position) for d in demos4]
    mv = learn_move(demos, CFG)
    assert mv.orientation is None and mv.task.start_orientation is None
    assert mv.step(0.01).quaternion is None
    with pytest.raises(ValueError, match="force"):
        learn_carry(demos, CFG)
    with pytest.raises(ValueError, match="force"):
        mv.reset(force_goal=30.0)
    with pytest.raises(ValueError, match="kind"):
        StagePrimitive.learn("lift", demos4, CFG)  # type: ignore[arg-type]


def test_plot_fusion(tmp_path, carry: StagePrimitive, demos4) -> None:
    png = tmp_path / "carry.png"
    carry.plot_fusion(png, demos4)
    assert png.stat().st_size > 10_000
