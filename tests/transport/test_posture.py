"""The posture-reference policies (wbc.transport.posture), each on its own."""

from __future__ import annotations

import typing

import numpy as np
import pytest

from wbc.transport.posture import (
    POLICIES,
    RELEASED,
    GraspPosture,
    HoldPosture,
    ModelPosture,
    TaskReference,
    TrackPosture,
    posture_policy,
)


class Ref:
    """Records what a policy asks of the reference (as the stack's posture task
    would hold it: all joints here)."""

    def __init__(self, value) -> None:
        self.value = np.asarray(value, float)
        self.calls: list[tuple[str, np.ndarray]] = []

    def set(self, q) -> None:
        self.value = np.asarray(q, float).copy()
        self.calls.append(("set", self.value.copy()))

    def approach(self, q, a) -> float:
        self.value = self.value + a * (q - self.value)
        self.calls.append(("approach", self.value.copy()))
        return float(np.max(np.abs(self.value - q)))


def test_track_follows_the_arm_in_free_space_and_holds_it_while_an_obstacle_is_near():
    pol, ref = TrackPosture(release=0.5, dt=0.01), Ref(np.zeros(3))
    q = np.array([0.1, 0.2, 0.3])
    pol.update(0, q, True, ref)
    assert ref.calls == [("set", pytest.approx(q))]
    for k in range(1, 5):                               # near: the reference is held
        pol.update(k, q + 0.1 * k, False, ref)
    assert len(ref.calls) == 1 and np.allclose(ref.value, q)


def test_track_releases_the_held_reference_first_order_then_tracks_again():
    """Gap after m ticks: (1 - dt/τ)^m of the gap when the obstacle went; tracking
    again once it is under RELEASED."""
    dt, tau = 0.01, 0.5
    pol, ref = TrackPosture(release=tau, dt=dt), Ref(np.zeros(2))
    pol.update(0, np.zeros(2), True, ref)
    pol.update(1, np.zeros(2), False, ref)              # the obstacle comes
    q = np.array([0.05, -0.02])                          # ... and moved the arm
    gap0 = 0.05
    m = 0
    while pol.releasing or m == 0:
        pol.update(2 + m, q, True, ref)
        m += 1
        if pol.releasing:
            assert ref.calls[-1][0] == "approach"
            assert np.max(np.abs(ref.value - q)) == pytest.approx(gap0 * (1 - dt / tau) ** m)
    n = int(np.ceil(np.log(RELEASED / gap0) / np.log(1 - dt / tau)))
    assert m == n                                        # released when under 1 mrad
    assert ref.calls[-1] == ("set", pytest.approx(q))     # ... then tracking
    pol.update(99, q + 0.3, True, ref)
    assert ref.calls[-1] == ("set", pytest.approx(q + 0.3))


def test_track_with_no_release_time_snaps_back_to_the_arm():
    pol, ref = TrackPosture(release=0.0, dt=0.01), Ref(np.zeros(2))
    pol.update(0, np.zeros(2), True, ref)
    pol.update(1, np.zeros(2), False, ref)
    pol.update(2, np.ones(2), True, ref)
    assert ref.calls[-1] == ("set", pytest.approx(np.ones(2))) and not pol.releasing
    with pytest.raises(ValueError, match="posture_release"):
        TrackPosture(release=-1.0, dt=0.01)


def test_hold_keeps_the_model_posture_in_free_space_and_the_arrival_posture_near():
    q_model = np.array([-0.5, 1.3])
    pol, ref = HoldPosture(q_model), Ref(q_model)
    pol.update(0, np.array([0.1, 0.2]), True, ref)
    assert ref.calls == []                               # free: the stack's own (model) one
    pol.update(1, np.array([0.2, 0.3]), False, ref)       # the obstacle arrives: hold here
    pol.update(2, np.array([0.4, 0.5]), False, ref)
    assert ref.calls == [("set", pytest.approx([0.2, 0.3]))]
    pol.update(3, np.array([0.4, 0.5]), True, ref)        # gone: back to the model's
    assert ref.calls[-1] == ("set", pytest.approx(q_model)) and len(ref.calls) == 2


def test_grasp_sets_the_first_ticks_posture_and_model_sets_nothing():
    pol, ref = GraspPosture(), Ref(np.zeros(2))
    for k in range(4):
        pol.update(k, np.full(2, 0.1 * (k + 1)), k % 2 == 0, ref)
    assert ref.calls == [("set", pytest.approx([0.1, 0.1]))]
    ref = Ref(np.zeros(2))
    for k in range(4):
        ModelPosture().update(k, np.ones(2), k % 2 == 0, ref)
    assert ref.calls == []


def test_the_policies_are_chosen_by_the_names_the_config_admits():
    from wbc.config.carry import PostureReferenceName

    assert set(POLICIES) == set(typing.get_args(PostureReferenceName))
    kinds = {n: type(posture_policy(n, 0.5, 0.01, np.zeros(2))) for n in POLICIES}
    assert kinds == {"track": TrackPosture, "hold": HoldPosture, "grasp": GraspPosture,
                     "model": ModelPosture}
    with pytest.raises(ValueError, match="track, hold, grasp, model.*'elsewhere'"):
        posture_policy("elsewhere", 0.5, 0.01, np.zeros(2))


def test_a_task_reference_sets_and_approaches_on_the_tasks_joints_only():
    class Task:
        index = np.array([2, 0])
        reference = np.array([1.0, -1.0])

    task = Task()
    ref = TaskReference(task)
    q = np.array([0.5, 9.0, 0.3])
    far = ref.approach(q, 0.25)
    np.testing.assert_allclose(task.reference, [1.0 + 0.25 * (0.3 - 1.0), -1.0 + 0.25 * 1.5])
    assert far == pytest.approx(0.75 * 1.5)
    ref.set(q)
    np.testing.assert_array_equal(task.reference, [0.3, 0.5])
    q[2] = 7.0                                           # a copy, not a view
    assert task.reference[0] == 0.3
