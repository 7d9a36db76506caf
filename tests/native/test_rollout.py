"""``NativeEngine.rollout``: ticks run in one C++ call equal the same ticks
stepped one by one (the same commands, the limits' memory, the pose target),
and a stack whose structure changes is rebuilt before its next tick."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from wbc.limits import JointAccelerationLimit, JointVelocityLimit
from wbc.native.testing import random_case, twins
from wbc.stack import load_stack


def _acc(stack) -> JointAccelerationLimit:
    return next(lim for lim in stack.limits if isinstance(lim, JointAccelerationLimit))


@pytest.mark.parametrize("name", ["basic.yaml", "carry.yaml"])
def test_rollout_equals_steps(root, name):
    """A far target moving on a line: the rollout's q and q' are those of
    ``step`` tick by tick (native: identical; the Python reference: to the
    solvers' tolerance), and afterwards the pose task holds the last target and
    the acceleration limit (carry.yaml) the last command."""
    a = load_stack(root / "tasks" / name)
    b = load_stack(root / "tasks" / name)
    ref = load_stack(root / "tasks" / name)
    ref.use_engine("python")
    rng = np.random.default_rng(61)
    case = random_case(rng, a, outside=-0.2, target_step=0.1)
    N = 60
    Ts = [pin.SE3(case.target.rotation, case.target.translation + 0.002 * k * np.ones(3))
          for k in range(N)]
    V = np.tile(np.r_[0.2, 0.2, 0.2, 0.0, 0.0, 0.0], (N, 1))
    Q, QD, ok = b._native.rollout(case.q, Ts, V)
    assert Q.shape == (N + 1, a.robot.nv) and QD.shape == (N, a.robot.nv) and ok.all()
    qa = qr = case.q.copy()
    for k in range(N):
        for s in (a, ref):
            s.pose.set_target(Ts[k], V[k])
        ca, cr = a.step(qa), ref.step(qr)
        assert ca.ok and cr.ok
        np.testing.assert_array_equal(QD[k], ca.q_dot)
        np.testing.assert_array_equal(Q[k + 1], ca.q_target)
        assert np.max(np.abs(cr.q_dot - ca.q_dot)) < 1e-6
        qa, qr = ca.q_target, cr.q_target
    assert np.max(np.abs(QD).max(axis=0)) > 0.05          # it moved
    np.testing.assert_array_equal(b.pose.target.homogeneous, Ts[-1].homogeneous)
    np.testing.assert_array_equal(b.pose.target_velocity, V[-1])
    if name == "carry.yaml":
        np.testing.assert_array_equal(_acc(b).previous, QD[-1])
        assert np.max(np.abs(np.diff(QD, axis=0))) <= np.max(_acc(b).a_max) * b.dt + 1e-9
    c = b.step(Q[-1])                                      # and it goes on from there
    a.pose.set_target(Ts[-1], V[-1])
    np.testing.assert_array_equal(c.q_dot, a.step(qa).q_dot)


def test_rollout_bad_input(root):
    st = load_stack(root / "tasks" / "basic.yaml")
    q = st.robot.q_ref.copy()
    with pytest.raises(ValueError, match="shape"):
        st._native.rollout(q[:3], [pin.SE3.Identity()])
    with pytest.raises(ValueError, match="velocities"):
        st._native.rollout(q, [pin.SE3.Identity()], np.zeros((2, 6)))


def test_a_limit_appended_is_seen(root):
    """``stack.limits.append(...)``: the next native tick rebuilds the engine from
    the stack's current limits (here a tighter velocity limit: the command obeys it)."""
    a, b = twins(root / "tasks" / "avoid.yaml")
    rng = np.random.default_rng(62)
    case = random_case(rng, a, outside=-0.2, target_step=0.3)
    for s in (a, b):
        s.pose.set_target(case.target)
        s.limits.append(JointVelocityLimit(s.robot, scale=0.05))
    ca, cb = a.step(case.q), b.step(case.q)
    assert b.engine == "native" and cb.engine == "native"
    assert np.all(np.abs(cb.q_dot) <= 0.05 * b.robot.limits.v_max + 1e-12)
    assert np.max(np.abs(ca.q_dot - cb.q_dot)) < 1e-9
    for s in (a, b):
        s.levels[0] = []                   # a level emptied: the pose task is gone
    ca, cb = a.step(case.q), b.step(case.q)
    assert np.max(np.abs(ca.q_dot - cb.q_dot)) < 1e-9
