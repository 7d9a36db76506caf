"""The multi-dimensional DMP with moving goal (A4-A10): fit, rollout, step, generalise."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from wbc.learning import DMP
from wbc.learning.rotation import rotation_between

T = 2.0
N = 1001


def min_jerk(u: np.ndarray) -> np.ndarray:
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def curved_path(u: np.ndarray) -> np.ndarray:
    """An arc in x-y with a lift in z [m], at rest at both ends."""
    m = min_jerk(u)
    return np.column_stack([0.55 + 0.30 * m, -0.20 + 0.25 * np.sin(np.pi * m) + 0.10 * m,
                            0.10 + 0.15 * m - 0.05 * np.sin(2 * np.pi * m)])


def _mj_traj() -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, T, N)
    y = np.column_stack([0.1 + 0.4 * min_jerk(t / T), -0.3 * min_jerk(t / T)])
    return t, y


def _curved() -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, T, N)
    return t, curved_path(t / T)


def _paper_rhs(dmp: DMP):
    """(A3), (A4)-(A5), (A8)-(A10) written out from the paper, independently of the code."""
    c, d = dmp.basis.centers, dmp.basis.widths
    g, th0, tau = dmp.goal, dmp.start, dmp.tau
    amp = np.where(dmp.goal_scaled, g - th0, dmp.fit_amplitude)

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        n = dmp.n_dims
        y, th2 = x[:n], x[n:]  # θ1 and θ2 = tau dθ1/dt
        s = np.exp(-dmp.alpha_phase * t / tau)
        phi = np.exp(-d * (s - c) ** 2)
        h = (dmp.weights @ phi) / phi.sum() * amp * s
        g_t = g + (th0 - g) * np.exp(-dmp.alpha_goal * t / tau)
        return np.concatenate([th2 / tau, (dmp.K * (g_t - y) - dmp.D * th2 + h) / tau])

    return rhs


@pytest.mark.parametrize("traj", [_mj_traj, _curved], ids=["min-jerk", "curved"])
def test_fit_then_rollout_reproduces_a_known_trajectory(traj) -> None:
    t, y = traj()
    dmp = DMP(y.shape[1]).fit(t, y)
    assert dmp.tau == pytest.approx(T)
    roll = dmp.rollout(dt=t[1] - t[0])
    rng = np.ptp(y, axis=0)
    rms = np.sqrt(np.mean((roll.y - y) ** 2, axis=0)) / rng
    assert np.all(rms < 0.01), rms  # issue: below 1 % of the range (we get ~1e-5)
    assert np.all(rms < 1e-4), rms
    settled = dmp.rollout(dt=0.01, t_end=1.5 * T)
    end_err = np.abs(settled.y[-1] - y[-1]) / rng
    assert np.all(end_err < 1e-3), end_err  # end point reached within 0.1 % of the range


@pytest.mark.parametrize("method", ["lstsq", "lwr"])
def test_the_a6_regressions_reproduce_too(method: str) -> None:
    t, y = _curved()
    dmp = DMP(3).fit(t, y, method=method)
    rms = np.sqrt(np.mean((dmp.rollout(t[1] - t[0]).y - y) ** 2, axis=0)) / np.ptp(y, axis=0)
    assert np.all(rms < 0.01), rms


def test_rollout_solves_the_papers_equations() -> None:
    """The rollout agrees with a tight DOP853 solution of (A8)-(A10), to second order in dt.

    The linear part is discretised exactly; the input ``K g~ + h`` is held piecewise
    linear, so the error is O(dt^2): ~5e-5 of the range at 10 ms, 100 times less at 1 ms.
    """
    t, y = _curved()
    dmp = DMP(3, goal_response="spring").fit(t, y)  # (A8-A10) alone
    dmp.configure(goal=dmp.goal + [0.05, -0.03, 0.02], start=dmp.start + 0.01)
    x0 = np.concatenate([dmp.start, np.zeros(3)])
    errs = []
    for dt in (0.01, 0.001):
        roll = dmp.rollout(dt=dt, t_end=1.2 * T)
        sol = solve_ivp(_paper_rhs(dmp), (0.0, roll.t[-1]), x0, t_eval=roll.t,
                        method="DOP853", rtol=1e-11, atol=1e-12)
        errs.append(np.abs(roll.y - sol.y[:3].T).max() / np.ptp(y))
        np.testing.assert_allclose(roll.yd, sol.y[3:].T / dmp.tau, atol=2e-3 * np.ptp(y))
    assert errs[0] < 1e-4, errs
    assert errs[1] < 2e-6, errs
    assert errs[0] / errs[1] > 50.0  # second order


def test_fitting_against_the_moving_goal_is_what_makes_the_rollout_reproduce() -> None:
    """NOTES.md: fit with g~(t), not the constant g of the paper's (A6)."""
    t, y = _curved()
    good = DMP(3).fit(t, y, method="lstsq")
    # the paper's (A6) as printed: f_target with the constant goal, then rolled out with (A10)
    naive = DMP(3, moving_goal=False).fit(t, y, method="lstsq")
    mixed = DMP(3).fit(t, y, method="lstsq")
    mixed.weights = naive.weights.copy()
    dt = t[1] - t[0]
    rng = np.ptp(y, axis=0)
    err_good = np.sqrt(np.mean((good.rollout(dt).y - y) ** 2, axis=0)) / rng
    err_mixed = np.sqrt(np.mean((mixed.rollout(dt).y - y) ** 2, axis=0)) / rng
    assert np.all(err_good < 1e-3)
    assert np.all(err_mixed > 0.05), err_mixed  # several % off: the moving goal is unaccounted


def test_moving_goal_removes_the_start_up_jump() -> None:
    """Peak |acc| over the first 5 % of the rollout, fixed goal vs moving goal (A8).

    A DMP whose forcing term does not cancel the spring at s = 1 jumps to
    K (g - θ0) / tau^2 at t = 0 with a fixed goal; with the moving goal the spring
    starts at zero.  Here: the bare point-to-point DMP (w = 0), fixed/moving = 9.3.
    (For a fitted, goal-scaled DMP both start like the demonstration: with
    alpha_2 = alpha_1 the moving goal is exactly inside the span of the forcing
    term, see test_fitted_moving_and_fixed_goal_dmps_agree.)
    """
    peaks = {}
    for moving in (True, False):
        dmp = DMP(1, moving_goal=moving)
        dmp.configure(start=[0.0], goal=[1.0], tau=T)
        dmp.goal_scaled[:] = True
        roll = dmp.rollout(dt=0.001, t_end=T)
        first = roll.t <= 0.05 * T
        peaks[moving] = np.abs(roll.ydd[first]).max()
        assert roll.y[-1, 0] == pytest.approx(1.0, abs=0.03)
    assert peaks[False] == pytest.approx(dmp.K / T**2)  # the jump, at t = 0
    ratio = peaks[False] / peaks[True]
    assert ratio > 8.0, ratio  # measured 9.3


def test_fitted_moving_and_fixed_goal_dmps_agree() -> None:
    """With alpha_2 = alpha_1, g~ - g = (θ0 - g) s: the forcing term absorbs it exactly."""
    t, y = _curved()
    a = DMP(3, moving_goal=True).fit(t, y)
    b = DMP(3, moving_goal=False).fit(t, y)
    for d in (a, b):
        d.configure(goal=d.goal + [0.1, 0.0, -0.05])
    np.testing.assert_allclose(a.rollout(0.01).y, b.rollout(0.01).y, atol=1e-6)


def test_stepper_reproduces_the_rollout() -> None:
    t, y = _curved()
    dmp = DMP(3).fit(t, y)
    dmp.configure(goal=dmp.goal + 0.02)
    roll = dmp.rollout(dt=0.01, t_end=1.5 * T)
    st = dmp.stepper()
    got = [st.step(0.01) for _ in range(len(roll.t) - 1)]
    ys = np.array([g.y for g in got])
    np.testing.assert_allclose(ys, roll.y[1:], atol=1e-9)
    np.testing.assert_allclose(np.array([g.yd for g in got]), roll.yd[1:], atol=1e-8)
    np.testing.assert_allclose(np.array([g.ydd for g in got]), roll.ydd[1:], atol=1e-7)
    assert got[-1].t == pytest.approx(roll.t[-1])
    assert got[-1].phase == pytest.approx(roll.phase[-1])


def test_generalisation_new_goal_keeps_the_shape() -> None:
    t, y = _curved()
    dmp = DMP(3).fit(t, y)
    base = dmp.rollout(0.01, t_end=1.5 * T)
    start, goal = dmp.start, dmp.goal
    new_goal = goal + 0.05 * np.ptp(y, axis=0) * [1.0, -1.0, 1.0]  # 5 % of each range
    dmp.configure(goal=new_goal)
    gen = dmp.rollout(0.01, t_end=1.5 * T)
    assert np.allclose(gen.y[-1], new_goal, atol=1e-3 * np.ptp(y))
    # shape: correlation of the normalised paths, per axis, above 0.99
    for j in range(3):
        a = (base.y[:, j] - start[j]) / (np.ptp(base.y[:, j]))
        b = (gen.y[:, j] - start[j]) / (np.ptp(gen.y[:, j]))
        assert np.corrcoef(a, b)[0, 1] > 0.99


def test_generalisation_new_start_and_goal_scale_goal_scaled_axes_exactly() -> None:
    t, y = _mj_traj()
    dmp = DMP(2).fit(t, y)
    assert dmp.goal_scaled.all()
    base = dmp.rollout(0.01)
    s0, g0 = dmp.start, dmp.goal
    s1, g1 = s0 + [0.2, 0.1], g0 + [0.5, -0.2]
    dmp.configure(start=s1, goal=g1)
    gen = dmp.rollout(0.01)
    # linear system: (y' - s1) = (g1 - s1)/(g0 - s0) * (y - s0)
    np.testing.assert_allclose(gen.y - s1, (base.y - s0) * (g1 - s1) / (g0 - s0), atol=1e-9)


def test_new_duration_scales_time() -> None:
    t, y = _curved()
    dmp = DMP(3).fit(t, y)
    base = dmp.rollout(0.01, t_end=T)
    dmp.configure(tau=2.0 * T)
    slow = dmp.rollout(0.02, t_end=2.0 * T)  # same number of steps, twice as long
    np.testing.assert_allclose(slow.t, 2.0 * base.t)
    np.testing.assert_allclose(slow.y, base.y, atol=1e-12)
    np.testing.assert_allclose(slow.yd, base.yd / 2.0, atol=1e-10)
    np.testing.assert_allclose(slow.ydd, base.ydd / 4.0, atol=1e-9)


def test_guard_goal_equal_to_start_uses_a_fixed_amplitude() -> None:
    """A loop that returns to its start: g - θ0 = 0 would kill the forcing term (A4)."""
    t = np.linspace(0.0, T, N)
    m = min_jerk(t / T)
    y = np.column_stack([0.3 + 0.2 * np.sin(np.pi * m), 0.1 + 0.1 * np.sin(2 * np.pi * m)])
    y[-1] = y[0]
    dmp = DMP(2).fit(t, y)
    assert not dmp.goal_scaled.any()
    np.testing.assert_allclose(dmp.fit_amplitude, np.ptp(y, axis=0))
    assert np.all(np.isfinite(dmp.weights))
    roll = dmp.rollout(t[1] - t[0])
    rms = np.sqrt(np.mean((roll.y - y) ** 2, axis=0)) / np.ptp(y, axis=0)
    assert np.all(rms < 0.01), rms
    # a new goal moves the attractor; the learned loop keeps its absolute size
    dmp.configure(goal=dmp.goal + [0.05, 0.0])
    gen = dmp.rollout(0.01, t_end=1.5 * T)
    assert gen.y[-1, 0] == pytest.approx(dmp.goal[0], abs=1e-3)
    assert np.ptp(gen.y[:, 1]) == pytest.approx(np.ptp(y[:, 1]), rel=0.05)


def test_similarity_scaling_rotates_and_scales_the_whole_path() -> None:
    t, y = _curved()
    dmp = DMP(3, scaling="similarity").fit(t, y)
    assert dmp.goal_scaled.all()
    base = dmp.rollout(0.01)
    s0, g0 = dmp.start, dmp.goal
    rot = rotation_between([1.0, 0.0, 0.0], [0.0, 1.0, 0.0])  # a quarter turn about z
    g1 = s0 + 1.3 * rot @ (g0 - s0)
    dmp.configure(goal=g1)
    gen = dmp.rollout(0.01)
    expected = s0 + 1.3 * (base.y - s0) @ rotation_between(g0 - s0, g1 - s0).T
    np.testing.assert_allclose(gen.y, expected, atol=1e-9)


def test_pause_and_resume_follow_the_same_path() -> None:
    t, y = _curved()
    dmp = DMP(3).fit(t, y)
    roll = dmp.rollout(0.001, t_end=1.5 * T)
    st = dmp.stepper()
    for _ in range(60):
        st.advance(0.01)
    st.pause(ramp=0.2)
    held = None
    for k in range(80):
        st.advance(0.01)
        if k == 30:
            held = (st.sigma, list(st.y))
        if k > 30:  # stopped: the phase and the position hold, the velocity reads zero
            assert st.sigma == held[0] and st.y == held[1]
            assert st.yd == [0.0, 0.0, 0.0]
    st.resume(ramp=0.2)
    for _ in range(100):
        st.advance(0.01)
        # at every tick the state lies on the unpaused path at the same phase time
        ref = np.array([np.interp(st.sigma, roll.t, roll.y[:, j]) for j in range(3)])
        np.testing.assert_allclose(st.y, ref, atol=1e-4 * np.ptp(y))  # the 10 ms FOH error
    assert st.speed == 1.0


def test_fit_rejects_bad_input() -> None:
    t, y = _curved()
    with pytest.raises(ValueError, match="shape"):
        DMP(2).fit(t, y)
    with pytest.raises(ValueError, match="increasing"):
        DMP(3).fit(t[::-1], y)
    with pytest.raises(ValueError, match="method"):
        DMP(3).fit(t, y, method="magic")  # type: ignore[arg-type]
    bad = y.copy()
    bad[5, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        DMP(3).fit(t, bad)
    with pytest.raises(ValueError, match="scaling"):
        DMP(3, scaling="none")  # type: ignore[arg-type]


def test_lwr_approximator_local_lines_fit_closer_with_fewer_basis_functions(tmp_path) -> None:
    """The second function approximator (dmpbbo's LWR: a line per basis function),
    selectable in LearnConfig: with 10 basis functions it reproduces the curved path
    ~7 times closer than the RBFN of (A4); step, rollout and files agree."""
    from wbc.learning import load_dmp, save_dmp

    t, y = _curved()
    rng = np.ptp(y, axis=0)

    def err(d: DMP) -> float:
        return float((np.sqrt(np.mean((d.rollout(t[1] - t[0]).y - y) ** 2, axis=0)) / rng).max())

    rbfn = DMP(3, n_basis=10).fit(t, y)
    lwr = DMP(3, n_basis=10, approximator="lwr").fit(t, y)
    assert lwr.weights.shape == (3, 20)
    assert err(lwr) < 0.2 * err(rbfn), (err(lwr), err(rbfn))
    for method in ("lstsq", "lwr"):
        assert err(DMP(3, n_basis=10, approximator="lwr").fit(t, y, method=method)) < 0.01
    lwr.configure(goal=lwr.goal + 0.02)
    roll = lwr.rollout(0.01, t_end=1.2 * T)
    st = lwr.stepper()
    np.testing.assert_allclose([st.step(0.01).y for _ in range(roll.t.size - 1)], roll.y[1:],
                               atol=1e-9)
    back = load_dmp(save_dmp(lwr, tmp_path / "lwr.json"))
    assert back.approximator == "lwr"
    np.testing.assert_allclose(back.rollout(0.01).y, lwr.rollout(0.01).y, rtol=1e-12)
