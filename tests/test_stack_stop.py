"""The safe stop never jumps by more than the acceleration limit allows
(issue 16): a tick the QP cannot solve, the loop's hold ticks and the native
rollout decelerate within ``a_max dt`` (and within the position limits)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.conftest import ROOT
from wbc.errors import NoSolutionFound
from wbc.stack import load_stack

A_MAX = 4.0   # rad/s^2


def _stack(tmp_path, engine: str):
    text = (ROOT / "tasks" / "avoid.yaml").read_text().replace(
        "../robots/baxter.yaml", str(ROOT / "robots" / "baxter.yaml"))
    text = text.replace("  - type: joint_velocity\n", "  - type: joint_velocity\n"
                        f"  - type: joint_acceleration\n    a_max: {A_MAX}\n")
    p = tmp_path / "acc.yaml"
    p.write_text(text)
    s = load_stack(p)
    s.use_engine(engine)
    return s


def _moving(stack, speed: float = 1.0):
    """Ramp every joint up to ``speed`` rad/s (within the limit) from the
    reference posture; returns (q, last command)."""
    robot = stack.robot
    q = robot.neutral()
    acc = next(lim for lim in stack.limits if lim.name == "joint_acceleration")
    qd = np.zeros(robot.nv)
    for _ in range(int(speed / (A_MAX * stack.dt)) + 1):
        qd = np.clip(qd + A_MAX * stack.dt, None, speed)
        acc.command_sent(qd)
        q = q + qd * stack.dt
    return q, qd


def _fail(stack):
    """Make the next solves raise NoSolutionFound (the QP cannot solve them)."""
    def boom(*a, **k):
        raise NoSolutionFound("forced", level=0, status="PROXQP_MAX_ITER_REACHED")
    stack.solve = boom


@pytest.mark.parametrize("engine", ["python", "native"])
def test_an_unsolved_tick_decelerates_within_the_acceleration_limit(tmp_path, engine):
    """Before: q' fell from 1 rad/s to 0 in one tick (100 rad/s^2, 25 x a_max)."""
    stack = _stack(tmp_path, engine)
    q, prev = _moving(stack)
    _fail(stack)
    for _ in range(40):
        cmd = stack.step(q)
        assert not cmd.ok and ("decelerating" in cmd.message) == bool(cmd.q_dot.any())
        assert np.abs(cmd.q_dot - prev).max() <= A_MAX * stack.dt + 1e-12
        np.testing.assert_allclose(cmd.q_target, q + cmd.q_dot * stack.dt)
        prev, q = cmd.q_dot, cmd.q_target
    assert not prev.any()                       # at rest after 1/(4 * 0.01) = 25 ticks
    assert stack.step(q).message.endswith("(holding position)")


def test_without_an_acceleration_limit_the_stop_holds_position(avoid_stack):
    q = avoid_stack.robot.neutral()
    _fail(avoid_stack)
    cmd = avoid_stack.step(q)
    assert not cmd.q_dot.any() and np.array_equal(cmd.q_target, q)
    assert "holding position" in cmd.message


def test_the_stop_never_crosses_a_joint_position_limit(tmp_path):
    """A joint running at 1 rad/s toward its upper limit, 2 cm away: braking
    within a_max would cross it, so the position limit wins (and says so)."""
    stack = _stack(tmp_path, "python")
    robot = stack.robot
    q, prev = _moving(stack)
    q[1] = robot.limits.q_max[1] - 0.02
    _fail(stack)
    for _ in range(40):
        cmd = stack.step(q)
        assert np.all(cmd.q_target <= robot.limits.q_max + 1e-12)
        assert np.all(cmd.q_target >= robot.limits.q_min - 1e-12)
        q = cmd.q_target


@settings(max_examples=25, deadline=None)
@given(v=st.lists(st.floats(-1.5, 1.5), min_size=7, max_size=7),
       fail=st.lists(st.booleans(), min_size=12, max_size=12))
def test_every_command_stays_within_a_max_dt_of_the_last(tmp_path_factory, v, fail):
    """Solved and unsolved ticks in any order, from any previous command
    within the velocity limits: |q'_k - q'_(k-1)| <= a_max dt, always."""
    stack = _stack(tmp_path_factory.mktemp("acc"), "python")
    robot = stack.robot
    acc = next(lim for lim in stack.limits if lim.name == "joint_acceleration")
    prev = np.asarray(v)
    acc.command_sent(prev)
    q = robot.neutral()
    robot.update(q)
    stack.pose.set_target(robot.ee_pose())
    solve = stack.solve
    for f in fail:
        if f:
            _fail(stack)
        else:
            stack.solve = solve
        cmd = stack.step(q)
        assert np.abs(cmd.q_dot - prev).max() <= A_MAX * stack.dt + 1e-9
        prev, q = cmd.q_dot, cmd.q_target


def test_the_native_rollout_decelerates_on_an_unsolvable_tick(tmp_path):
    """rollout (the loop in C++): a NaN target makes a tick unsolvable; the
    command there decelerates (it was 0: a jump from the previous one)."""
    stack = _stack(tmp_path, "native")
    robot = stack.robot
    q0 = robot.neutral()
    robot.update(q0)
    T0 = robot.ee_pose()
    targets = [pin.SE3(T0.rotation, T0.translation + [0.0, 0.0, 0.004 * k]) for k in range(30)]
    Q, QD, ok = stack._native.rollout(q0, targets[:15])
    bad = targets[15].homogeneous.copy()
    bad[0, 3] = np.nan
    H = np.array([t.homogeneous for t in targets[15:]])
    H[0] = bad
    Q2, QD2, ok2 = stack._native.rollout(Q[-1], H)
    assert not ok2[0]
    both = np.vstack([QD, QD2])
    assert np.abs(np.diff(both, axis=0)).max() <= A_MAX * stack.dt + 1e-9
    assert np.abs(QD[-1]).max() > 0.05 and np.abs(QD2[0]).max() > 0   # it was moving, still is
