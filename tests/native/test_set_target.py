"""The compiled per-tick stores (installed by :mod:`wbc.native`):
``PoseTask.set_target`` (``wbc.tasks.pose._compiled_set_target``)
and ``PositionTask.set_target`` (``wbc.tasks.position._compiled_set_target``).
What they store equals what the Python code stores, bit for bit; whatever they
do not take (not a pin.SE3, a value that is not a float64 array of the size, a
non-finite value, a replaced ``target_velocity``) they leave untouched and hand
back to the Python code (which raises on bad input)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import wbc
from wbc.tasks import pose as pose_module

NAN, INF = float("nan"), float("inf")


@pytest.fixture()
def robot(baxter):
    return baxter            # (tests/conftest.py's: Baxter at its neutral posture)


def _stored(task) -> tuple[np.ndarray, np.ndarray, object]:
    return task.target.homogeneous.copy(), task.target_velocity.copy(), task._desired


def test_it_is_installed_and_stores_what_the_python_code_stores(robot, monkeypatch):
    f = pose_module._compiled_set_target
    assert f is not None
    rng = np.random.default_rng(7)
    pin.seed(7)
    a, b = wbc.PoseTask(robot), wbc.PoseTask(robot)
    for k in range(200):
        M = pin.SE3.Random()
        M.translation = rng.normal(size=3) * 10.0 ** rng.integers(-300, 300)
        v = None if k % 3 == 0 else rng.normal(size=6) * 10.0 ** rng.integers(-300, 300)
        a.desired_pose(robot)                       # a cached x^_d, to be dropped
        assert f(a, M, v) is True
        with monkeypatch.context() as m:
            m.setattr(pose_module, "_compiled_set_target", None)
            b.set_target(M, v)
        ha, va, da = _stored(a)
        hb, vb, db = _stored(b)
        np.testing.assert_array_equal(ha, hb)
        np.testing.assert_array_equal(va, vb)
        assert da is None and db is None
        assert a.target is not M                    # a copy: the caller's pose edited later
        M.translation = np.zeros(3)                 # changes nothing stored
        np.testing.assert_array_equal(a.target.homogeneous, ha)
    v = np.arange(6.0)
    assert f(a, pin.SE3.Identity(), v)
    v[0] = 9.0
    assert a.target_velocity[0] == 0.0              # copied, not held
    assert f(a, pin.SE3.Identity(), a.target_velocity)   # its own array: kept
    np.testing.assert_array_equal(a.target_velocity, np.arange(6.0))


def _bad_pose(value: float) -> pin.SE3:
    M = pin.SE3.Identity()
    M.translation = np.array([0.5, value, 0.2])
    return M


@pytest.mark.parametrize("pose, velocity", [
    (_bad_pose(NAN), None),
    (_bad_pose(INF), np.zeros(6)),
    (pin.SE3.Identity().homogeneous, None),                  # not a pin.SE3
    (pin.SE3.Identity(), [0.0] * 6),                         # not an array
    (pin.SE3.Identity(), np.zeros(6, dtype=np.float32)),
    (pin.SE3.Identity(), np.zeros(6).astype(">f8")),
    (pin.SE3.Identity(), np.zeros(12)[::2]),                 # not C-contiguous
    (pin.SE3.Identity(), np.zeros(5)),
    (pin.SE3.Identity(), np.zeros((1, 6))),
    (pin.SE3.Identity(), np.array([0, 0, 0, 0, NAN, 0.0])),
    (pin.SE3.Identity(), np.array([0, -INF, 0, 0, 0, 0.0])),
])
def test_what_it_does_not_take_it_leaves_untouched(robot, pose, velocity):
    task = wbc.PoseTask(robot)
    task.set_target(_bad_pose(0.3), np.ones(6))
    before = _stored(task)
    target = task.target
    assert pose_module._compiled_set_target(task, pose, velocity) is False
    assert task.target is target
    np.testing.assert_array_equal(task.target_velocity, before[1])


def test_a_replaced_target_velocity_goes_to_the_python_code(robot):
    task = wbc.PoseTask(robot)
    task.target_velocity = [0.0] * 6                          # not an array any more
    assert pose_module._compiled_set_target(task, pin.SE3.Identity(), np.ones(6)) is False
    task.target_velocity = np.zeros(6)[::-1]                 # a view with a negative stride
    assert pose_module._compiled_set_target(task, pin.SE3.Identity(), np.ones(6)) is False
    task.set_target(pin.SE3.Identity(), np.ones(6))          # the Python code stores it
    np.testing.assert_array_equal(task.target_velocity, np.ones(6))


# ---------------------------------------------------- PositionTask.set_target
def test_position_store_is_installed_and_stores_what_the_python_code_stores(robot, monkeypatch):
    from wbc.tasks import position as position_module

    f = position_module._compiled_set_target
    assert f is not None
    rng = np.random.default_rng(11)
    a, b = wbc.PositionTask(robot), wbc.PositionTask(robot)
    for k in range(200):
        p = rng.normal(size=3) * 10.0 ** rng.integers(-300, 300)
        v = None if k % 3 == 0 else rng.normal(size=3) * 10.0 ** rng.integers(-300, 300)
        assert f(a, p, v) is True
        with monkeypatch.context() as m:
            m.setattr(position_module, "_compiled_set_target", None)
            b.set_target(p, v)
        np.testing.assert_array_equal(a.target, b.target)
        np.testing.assert_array_equal(a.target_velocity, b.target_velocity)
        assert a.target.dtype == b.target.dtype and a.target.shape == b.target.shape == (3,)
        assert a.target is not p                    # a copy: the caller's array edited later
        p[0] = 7.0                                  # changes nothing stored
        assert a.target[0] == b.target[0]
    v = np.arange(3.0)
    assert f(a, np.zeros(3), v)
    v[0] = 9.0
    assert a.target_velocity[0] == 0.0              # copied, not held
    assert f(a, np.zeros(3), a.target_velocity)     # its own array: kept
    np.testing.assert_array_equal(a.target_velocity, np.arange(3.0))
    assert f(a, np.arange(6.0)[1:4], None)          # a contiguous view of a longer array
    np.testing.assert_array_equal(a.target, [1.0, 2.0, 3.0])


@pytest.mark.parametrize("position, velocity", [
    (np.array([0.5, NAN, 0.2]), None),
    (np.array([0.5, 0.1, INF]), np.zeros(3)),
    ([0.5, 0.1, 0.2], None),                                 # not an array
    (np.zeros(3, dtype=np.float32), None),
    (np.zeros(3).astype(">f8"), None),
    (np.zeros(6)[::2], None),                                # not C-contiguous
    (np.zeros(4), None),
    (np.zeros((1, 3)), None),
    (np.zeros(3), [0.0] * 3),
    (np.zeros(3), np.array([0.0, NAN, 0.0])),
    (np.zeros(3), np.zeros(2)),
])
def test_position_store_leaves_what_it_does_not_take_untouched(robot, position, velocity):
    from wbc.tasks import position as position_module

    task = wbc.PositionTask(robot)
    task.set_target(np.array([0.5, 0.3, 0.2]), np.ones(3))
    target = task.target
    assert position_module._compiled_set_target(task, position, velocity) is False
    assert task.target is target
    np.testing.assert_array_equal(task.target, [0.5, 0.3, 0.2])
    np.testing.assert_array_equal(task.target_velocity, np.ones(3))


def test_position_bad_input_still_raises(robot):
    task = wbc.PositionTask(robot)
    with pytest.raises(ValueError, match="must be finite"):
        task.set_target(np.array([0.0, NAN, 0.0]))
    with pytest.raises(ValueError, match="shape"):
        task.set_target(np.zeros(4))
    task.target_velocity = np.zeros(6)[::2]                 # replaced: the Python code stores
    task.set_target(np.zeros(3), np.ones(3))
    np.testing.assert_array_equal(task.target_velocity, np.ones(3))
