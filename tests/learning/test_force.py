"""The force DMP (A11-A13): own gains, same phase as the motion DMPs."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.learning import DMP, ForceDMP, PhaseStepper

T = 3.0


def _profiles() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.linspace(0.0, T, 601)
    m = 10 * (t / T) ** 3 - 15 * (t / T) ** 4 + 6 * (t / T) ** 5
    pos = np.column_stack([0.5 + 0.3 * m, -0.1 + 0.1 * np.sin(np.pi * m), 0.2 + 0.0 * m])
    force = 20.0 + 4.0 * np.sin(np.pi * m) ** 2  # squeeze force, same at start and end
    return t, pos, force


def test_paper_gains_and_fit() -> None:
    t, _, f = _profiles()
    fd = ForceDMP().fit(t, f)
    assert (fd.N, fd.M) == (25.0, 25.0**2 / 4)
    assert fd.names == ("f",)
    assert ForceDMP(N=30.0).M == pytest.approx(225.0)
    roll = fd.rollout(t[1] - t[0])
    rms = np.sqrt(np.mean((roll.y[:, 0] - f) ** 2))
    assert rms < 0.01 * np.ptp(f), rms
    # f_g == f_0: the guard of (A13) gives a fixed amplitude (the profile's range)
    assert not fd.goal_scaled[0]
    assert fd.fit_amplitude[0] == pytest.approx(np.ptp(f))


def test_heavier_box_new_force_goal_and_start_shift_the_profile() -> None:
    t, _, f = _profiles()
    fd = ForceDMP().fit(t, f)
    base = fd.rollout(0.01, t_end=1.5 * T)
    fd.configure(start=[30.0], goal=[30.0])  # a heavier box: 10 N more squeeze
    heavy = fd.rollout(0.01, t_end=1.5 * T)
    np.testing.assert_allclose(heavy.y, base.y + 10.0, atol=1e-9)


def test_new_force_goal_alone_ramps_smoothly_thanks_to_the_moving_goal() -> None:
    """Fixed-amplitude force DMP, new goal only, through the spring (A8-A10) alone:
    peak |d²f/dt²| over the first 5 %."""
    t, _, f = _profiles()
    peaks = {}
    for moving in (True, False):
        fd = ForceDMP(moving_goal=moving, goal_response="spring").fit(t, f)
        fd.configure(goal=[30.0])
        roll = fd.rollout(0.001, t_end=2.0 * T)
        peaks[moving] = np.abs(roll.ydd[roll.t <= 0.05 * T, 0]).max()
        assert roll.y[-1, 0] == pytest.approx(30.0, abs=0.01)
    assert peaks[False] / peaks[True] > 8.0  # measured 9.3


def test_new_force_goal_alone_is_reached_by_the_nominal_end_along_a_minimum_jerk() -> None:
    """The default goal response of a fixed-amplitude dimension: the learned profile plus
    a minimum-jerk transfer to the new goal, complete when the stage is finished
    (through the spring alone it is still 2.5 % of the change short at t = tau)."""
    t, _, f = _profiles()
    base = ForceDMP().fit(t, f).rollout(0.001, t_end=2.0 * T)
    lagging = ForceDMP(goal_response="spring").fit(t, f).configure(goal=[30.0])
    fd = ForceDMP().fit(t, f).configure(goal=[30.0])
    delta = 30.0 - f[-1]
    roll = fd.rollout(0.001, t_end=2.0 * T)
    u = np.clip(roll.t / T, 0.0, 1.0)
    mj = 10 * u**3 - 15 * u**4 + 6 * u**5
    np.testing.assert_allclose(roll.y[:, 0] - base.y[:, 0], delta * mj, atol=2e-3 * delta)
    at_end = int(round(T / 0.001))
    assert abs(roll.y[at_end, 0] - 30.0) < 1e-3 * np.ptp(f)  # at the goal when finished
    assert np.abs(roll.y[at_end:, 0] - 30.0).max() < 1e-3 * np.ptp(f)  # and it stays
    spring = lagging.rollout(0.001, t_end=2.0 * T)
    assert abs(spring.y[at_end, 0] - 30.0) > 0.02 * delta
    # no start-up jump either: the first 5 % accelerate like the minimum jerk (60 u)
    first = roll.t <= 0.05 * T
    jump = np.abs(roll.ydd[first, 0] - base.ydd[first, 0]).max()
    assert jump < 4.0 * delta / T**2


def test_force_and_motion_share_one_phase_through_pause_and_resume() -> None:
    t, pos, f = _profiles()
    motion = DMP(3).fit(t, pos)
    fd = ForceDMP().fit(t, f)
    ref_m = motion.rollout(0.001, t_end=1.5 * T)
    ref_f = fd.rollout(0.001, t_end=1.5 * T)
    st = PhaseStepper([motion, fd])
    log = []
    for k in range(400):
        if k == 100:
            st.pause(ramp=0.15)
        if k == 180:
            st.resume(ramp=0.15)
        st.advance(0.01)
        log.append((st.t, st.sigma, list(st.y)))
    for _, sigma, y in log:
        # motion and force are both where the unpaused rollouts are at that phase time
        want = [np.interp(sigma, ref_m.t, ref_m.y[:, j]) for j in range(3)]
        want.append(np.interp(sigma, ref_f.t, ref_f.y[:, 0]))
        np.testing.assert_allclose(y[:3], want[:3], atol=1e-4 * 0.3)
        assert y[3] == pytest.approx(want[3], abs=1e-4 * np.ptp(f))
    # the wall clock ran on while the phase stood still: 1 s, two smoothstep ramps of
    # 0.15 s (each advances the phase by half its length), 0.65 s stopped, then 2.05 s
    assert log[-1][0] == pytest.approx(4.0)
    assert log[-1][1] == pytest.approx(1.0 + 0.075 + 0.075 + 2.05, abs=1e-9)


def test_phase_stepper_needs_one_duration() -> None:
    t, pos, f = _profiles()
    motion = DMP(3).fit(t, pos)
    fd = ForceDMP().fit(t[:300], f[:300])
    with pytest.raises(ValueError, match="share tau"):
        PhaseStepper([motion, fd])
