"""The joint acceleration limit: |q'_k - q'_{k-1}| <= a_max dt, always feasible."""

from __future__ import annotations

import copy

import numpy as np
import pinocchio as pin
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.conftest import ROOT
from wbc.errors import ConfigError
from wbc.limits import JointAccelerationLimit, JointPositionLimit, JointVelocityLimit
from wbc.tasks import TickContext

CARRY = ROOT / "tasks" / "carry.yaml"
TOL = 1e-6
_cache: dict = {}


def _stack():
    """The carry's stack (tasks/carry.yaml), loaded once; its limit reset per use."""
    from wbc.stack import load_stack

    if "s" not in _cache:
        _cache["s"] = load_stack(CARRY)
    stack = _cache["s"]
    _acc(stack).reset()
    return stack


def _acc(stack) -> JointAccelerationLimit:
    return next(lim for lim in stack.limits if isinstance(lim, JointAccelerationLimit))


def _elbow_pairs(robot, offset=(0.0, 0.12, 0.0)):
    elbow = robot.frame_pose(robot.frame_id("right_lower_elbow")).translation
    return robot.capsules.closest_pairs((elbow + np.asarray(offset))[None], max_distance=0.5)


def test_carry_stack_declares_the_limit():
    stack = _stack()
    acc = _acc(stack)
    assert [type(lim).__name__ for lim in stack.limits] == [
        "JointPositionLimit", "JointVelocityLimit", "JointAccelerationLimit"]
    assert np.all(acc.a_max > 0) and acc.a_max.shape == (stack.robot.nv,)
    assert {type(c).__name__ for c in acc.companions} == {"JointPositionLimit",
                                                          "JointVelocityLimit"}


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(u=st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7),
       edge=st.floats(0.0, 1.0),
       targets=st.lists(st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6),
                        min_size=1, max_size=4),
       obstacle=st.booleans())
def test_commands_never_jump_by_more_than_a_max_dt(u, edge, targets, obstacle):
    """From rest, at random configurations (many right at a position limit),
    with far targets that jump every few ticks and an obstacle at the elbow:
    every command differs from the previous one by at most ``a_max dt`` per joint,
    stays within the velocity and position limits, and no tick needs relaxing."""
    stack = _stack()
    robot, acc, dt = stack.robot, _acc(stack), stack.dt
    lo, hi = robot.limits.q_min, robot.limits.q_max
    q = 0.5 * (lo + hi) + 0.5 * (hi - lo) * np.clip(np.asarray(u) * (1 + edge), -1, 1)
    prev = np.zeros(robot.nv)
    for k in range(24):
        push = np.asarray(targets[(k // 6) % len(targets)])
        robot.update(q)
        stack.pose.set_target(robot.ee_pose() * pin.SE3(pin.exp3(push[3:]), 0.4 * push[:3]))
        cmd = stack.step(q, _elbow_pairs(robot) if obstacle else ())
        assert cmd.ok, cmd.message
        assert np.all(np.abs(cmd.q_dot - prev) <= acc.a_max * dt + TOL), (k, cmd.q_dot - prev)
        assert np.all(np.abs(cmd.q_dot) <= robot.limits.v_max + TOL)
        assert np.all(cmd.q_target >= lo - TOL) and np.all(cmd.q_target <= hi + TOL)
        assert acc.relaxed == [] and not any("acceleration" in w for w in cmd.warnings)
        np.testing.assert_array_equal(acc.previous, cmd.q_dot)
        prev, q = cmd.q_dot, cmd.q_target       # perfect tracking (A30)


@settings(max_examples=200, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])   # (it is updated)
@given(u=st.lists(st.floats(-1.3, 1.3), min_size=7, max_size=7),
       prev=st.lists(st.floats(-6.0, 6.0), min_size=7, max_size=7),
       dt=st.sampled_from([0.001, 0.01, 0.05]),
       a=st.floats(0.1, 50.0))
def test_the_box_is_always_feasible_with_the_position_and_velocity_limits(baxter, u, prev,
                                                                          dt, a):
    """Any state (joints beyond their limits, a previous command beyond the
    velocity limits, any dt): the box is non-empty, inside what the position
    and velocity limits allow, equal to the intersection when that is not empty,
    else the allowed command nearest to the previous one."""
    pos, vel = JointPositionLimit(baxter), JointVelocityLimit(baxter)
    acc = JointAccelerationLimit(baxter, a, companions=[pos, vel], braking=False)
    lo_q, hi_q = baxter.limits.q_min, baxter.limits.q_max
    q = 0.5 * (lo_q + hi_q) + 0.5 * (hi_q - lo_q) * np.asarray(u)
    baxter.update(q)
    ctx = TickContext(dt)
    acc.command_sent(np.asarray(prev))
    lb, ub = acc.box(baxter, ctx)
    assert np.all(lb <= ub)
    p_lb, p_ub = pos.box(baxter, ctx)
    v_lb, v_ub = vel.box(baxter, ctx)
    P_lb, P_ub = np.maximum(p_lb, v_lb), np.minimum(p_ub, v_ub)
    # a joint beyond its position limit by more than v_max dt: sent back at the
    # velocity limit (Stack.constraints' rule), the only command allowed
    bad = P_lb > P_ub
    back_down = bad & (P_ub < 0)
    P_ub = np.where(back_down, P_lb, P_ub)
    P_lb = np.where(bad & ~back_down, P_ub, P_lb)
    ok = np.ones(baxter.nv, dtype=bool)
    assert np.all(lb[ok] >= P_lb[ok] - TOL) and np.all(ub[ok] <= P_ub[ok] + TOL)
    A_lb, A_ub = np.asarray(prev) - a * dt, np.asarray(prev) + a * dt
    meet = ok & (np.maximum(P_lb, A_lb) <= np.minimum(P_ub, A_ub))
    np.testing.assert_allclose(lb[meet], np.maximum(P_lb, A_lb)[meet])
    np.testing.assert_allclose(ub[meet], np.minimum(P_ub, A_ub)[meet])
    relax = ok & ~meet
    nearest = np.clip(np.asarray(prev), P_lb, P_ub)
    np.testing.assert_allclose(lb[relax], nearest[relax])
    np.testing.assert_allclose(ub[relax], nearest[relax])
    assert sorted(acc.relaxed) == sorted(baxter.joint_names[i] for i in np.flatnonzero(relax))
    # with the braking bound too: still non-empty and inside the position/velocity box
    acc.braking = True
    lb, ub = acc.box(baxter, ctx)
    assert np.all(lb <= ub)
    assert np.all(lb[ok] >= P_lb[ok] - TOL) and np.all(ub[ok] <= P_ub[ok] + TOL)


def test_braking_keeps_a_joint_able_to_stop_before_its_limit(baxter):
    """Driven at full speed into its upper limit, a joint slows down in time and
    stops at the limit, never beyond it, and never decelerating by more than a_max."""
    pos, vel = JointPositionLimit(baxter), JointVelocityLimit(baxter)
    acc = JointAccelerationLimit(baxter, 3.0, companions=[pos, vel])
    dt, j = 0.01, 3
    q = 0.5 * (baxter.limits.q_min + baxter.limits.q_max)
    v = np.zeros(baxter.nv)
    for _ in range(400):
        baxter.update(q)
        lb, ub = acc.box(baxter, TickContext(dt))
        assert acc.relaxed == []
        v_new = v.copy()
        v_new[j] = ub[j]                   # as fast as allowed, towards q_max
        assert abs(v_new[j] - v[j]) <= 3.0 * dt + TOL
        acc.command_sent(v_new)
        v, q = v_new, q + v_new * dt
        assert q[j] <= baxter.limits.q_max[j] + 1e-9
    assert q[j] == pytest.approx(baxter.limits.q_max[j], abs=1e-3) and abs(v[j]) < 0.05


def test_ee_task_converges_under_the_limit():
    """A 5 cm, 0.2 rad step of the EE target: the hard bound turns the first
    ticks into a ramp, then the pose error decays to nothing."""
    stack = _stack()
    robot, acc = stack.robot, _acc(stack)
    q = robot.q_ref.copy()
    robot.update(q)
    target = robot.ee_pose() * pin.SE3(pin.exp3(np.array([0.0, 0.2, 0.0])),
                                       np.array([0.05, -0.03, 0.02]))
    stack.pose.set_target(target)
    prev = np.zeros(robot.nv)
    errs = []
    for _ in range(300):
        cmd = stack.step(q, ())
        assert cmd.ok
        assert np.all(np.abs(cmd.q_dot - prev) <= acc.a_max * stack.dt + TOL)
        prev, q = cmd.q_dot, cmd.q_target
        robot.update(q)
        errs.append(np.linalg.norm(pin.log6(robot.ee_pose().actInv(target)).vector))
    assert errs[0] > 0.04
    assert errs[-1] < 1e-4


def test_a_held_tick_decelerates_from_the_previous_command():
    """A tick the stack cannot solve stops within the limit (issue 16: it sent 0,
    a jump of 0.5 rad/s = 12.5 x a_max dt): the command sent, and the next
    bound's centre, is the previous one slowed by a_max dt."""
    stack = _stack()
    acc = _acc(stack)
    acc.command_sent(np.full(stack.robot.nv, 0.5))
    q_bad = np.full(stack.robot.nv, np.nan)
    q_ok = stack.robot.q_ref.copy()
    cmd = stack.step(q_ok, ())          # a valid tick first (the hold needs a last good q)
    prev = acc.previous.copy()
    cmd = stack.step(q_bad, ())
    assert not cmd.ok and "decelerating" in cmd.message
    np.testing.assert_array_equal(acc.previous, cmd.q_dot)
    assert np.all(np.abs(cmd.q_dot - prev) <= acc.a_max * stack.dt + 1e-12)
    assert np.all(np.abs(cmd.q_dot) < np.abs(prev) + 1e-12)


def test_bad_a_max_in_python_is_a_clear_error(baxter):
    for bad, word in ((0.0, "> 0"), (-1.0, "> 0"), (float("nan"), "finite"),
                      ([1.0, 2.0], "1 or 7"), ({"right_s0": 1.0}, "misses"),
                      ({**{j: 1.0 for j in baxter.joint_names}, "left_s0": 1.0}, "left_s0")):
        with pytest.raises(ValueError, match=word):
            JointAccelerationLimit(baxter, bad)


# ---------------------------------------------------------------- the schema
CARRY_DATA = yaml.safe_load(CARRY.read_text())
ACC = 2    # index of the joint_acceleration constraint in tasks/carry.yaml


def _write(tmp_path, change):
    data = copy.deepcopy(CARRY_DATA)
    data["robot"] = str(ROOT / "robots" / "baxter.yaml")
    change(data["constraints"][ACC])
    p = tmp_path / "stack.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def _set(key, value):
    def apply(c):
        c[key] = value
    return apply


def _joint(name, value):
    def apply(c):
        c["a_max"][name] = value
    return apply


def _drop(name):
    def apply(c):
        del c["a_max"][name]
    return apply


@pytest.mark.parametrize("change, field, value, words", [
    (_set("a_max", -2.0), "constraints[2].a_max", -2.0, "greater than 0"),
    (_set("a_max", "fast"), "constraints[2].a_max", "fast", "number"),
    (_joint("right_s1", 0.0), "constraints[2].a_max.right_s1", 0.0, "greater than 0"),
    (_joint("right_elbow", 3.0), "constraints[2].a_max.right_elbow", "right_elbow",
     "not a controlled joint"),
    (_drop("right_w2"), "constraints[2].a_max", None, "right_w2"),
    (_set("braking", "sometimes"), "constraints[2].braking", "sometimes", "bool"),
    (_set("a_mx", 3.0), "constraints[2].a_mx", 3.0, "unknown key"),
])
def test_schema_rejects_bad_values_naming_file_field_and_value(tmp_path, change, field,
                                                               value, words):
    from wbc.stack import load_stack

    path = _write(tmp_path, change)
    with pytest.raises(ConfigError) as exc:
        load_stack(path)
    err, msg = exc.value, str(exc.value)
    assert err.file == str(path) and str(path) in msg
    assert err.field is not None and err.field.startswith(field), (err.field, msg)
    if value is not None:
        assert err.value == value and repr(value) in msg
    assert words.lower() in msg.lower(), msg


def test_schema_accepts_one_value_for_all_joints(tmp_path):
    from wbc.stack import load_stack

    stack = load_stack(_write(tmp_path, _set("a_max", 5.0)))
    np.testing.assert_allclose(_acc(stack).a_max, 5.0)
