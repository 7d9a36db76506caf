"""The stepper beyond the open-loop rollout (issue 18), against closed forms:
start and goal velocity, a goal change while running, phase stopping, couplings."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from wbc.learning import DMP
from wbc.learning.coupling import ObstacleAvoidance, hoffmann_acceleration

T = 2.0


def _free(**kw) -> DMP:
    """A 2-D DMP without forcing term (w = 0): the linear system of (A8-A10)."""
    dmp = DMP(2, goal_response="spring", **kw)
    dmp.configure(start=[0.1, -0.2], goal=[0.5, 0.3], tau=T)
    return dmp


def _closed_form(dmp: DMP, t: np.ndarray) -> np.ndarray:
    """``tau^2 y'' + D tau y' + K y = K g~(t) + D tau g_d`` with ``K = D^2 / 4``, from
    ``y(0) = θ0``, ``y'(0) = v0``: ``g~ = g(t) + C e^{-a t / tau}``, ``g(t) = g + g_d
    (t - tau)``, ``C = θ0 - g(0)``; particular ``g(t) + A e^{-a t/tau}`` with
    ``A = K C / (a - D/2)^2``; homogeneous ``(c1 + c2 t) e^{-w t}``, ``w = D / (2 tau)``."""
    tau, k, d, a = dmp.tau, dmp.K, dmp.D, dmp.alpha_goal
    th0, g, gd, v0 = dmp.start, dmp.goal, dmp.goal_velocity, dmp.start_velocity
    w = d / (2 * tau)
    c = th0 - (g - gd * tau)
    amp = k * c / (a - d / 2) ** 2
    c1 = c - amp
    c2 = v0 - gd + amp * a / tau + w * c1
    tt = t[:, None]
    return (g + gd * (tt - tau) + amp * np.exp(-a * tt / tau)
            + (c1 + c2 * tt) * np.exp(-w * tt))


@pytest.mark.parametrize(("v0", "gd"), [([0.0, 0.0], [0.0, 0.0]), ([0.4, -0.9], [0.0, 0.0]),
                                        ([0.0, 0.0], [0.05, -0.1]), ([-0.3, 0.2], [0.1, 0.02])])
def test_linear_system_without_forcing_is_the_closed_form(v0, gd) -> None:
    """Analytic: w = 0, any start velocity and goal velocity; rollout and stepper."""
    dmp = _free()
    dmp.configure(start_velocity=v0, goal_velocity=gd)
    roll = dmp.rollout(0.001, t_end=2.0 * T)
    ref = _closed_form(dmp, roll.t)
    np.testing.assert_allclose(roll.y, ref, atol=2e-7)
    np.testing.assert_allclose(roll.yd[0], v0, atol=1e-12)
    st = dmp.stepper()
    got = np.array([st.step(0.01).y for _ in range(400)])
    np.testing.assert_allclose(got, _closed_form(dmp, 0.01 * np.arange(1, 401)), atol=2e-5)
    # with a goal velocity the DMP ends up moving with the goal, on it
    end = roll.t[-1]
    np.testing.assert_allclose(roll.y[-1], dmp.goal + np.array(gd) * (end - T), atol=2e-4)
    np.testing.assert_allclose(roll.yd[-1], gd, atol=2e-3)


def test_an_exact_forcing_term_in_the_basis_span_is_recovered() -> None:
    """Analytic: a trajectory made by known weights is fitted back to them (both fits)."""
    rng = np.random.default_rng(2)
    true = DMP(2, n_basis=15, goal_response="spring", amplitude_tol=0.0)
    true.configure(start=[0.0, 0.2], goal=[1.0, -0.4], tau=T)
    true.fit_amplitude = np.ones(2)  # a forcing term of fixed (absolute) size
    true.weights = rng.normal(size=(2, 15)) * 50.0
    dt = 0.002
    # the fit takes the trajectory's end as the goal: choose g so that the rollout ends
    # there at t = tau (with a fixed forcing the end is affine in g, y(tau) = p g + q)
    g1, g2 = np.array([1.0, -0.4]), np.array([2.0, 0.6])
    e1 = true.configure(goal=g1).rollout(dt, t_end=T).y[-1]
    e2 = true.configure(goal=g2).rollout(dt, t_end=T).y[-1]
    p = (e2 - e1) / (g2 - g1)
    true.goal = (e1 - p * g1) / (1.0 - p)
    roll = true.rollout(dt, t_end=T)
    np.testing.assert_allclose(roll.y[-1], true.goal, atol=1e-9)
    for method in ("lstsq", "rollout"):
        fit = DMP(2, n_basis=15, goal_response="spring", amplitude_tol=0.0)
        fit.fit(roll.t, roll.y, roll.yd, roll.ydd, method=method, tail=0.0)
        assert fit.goal_scaled.all()
        s = np.linspace(0.01, 1.0, 200)
        np.testing.assert_allclose(fit.forcing(s), true.forcing(s), rtol=1e-6,
                                   atol=1e-6 * np.abs(true.forcing(s)).max())
        np.testing.assert_allclose(fit.rollout(dt, t_end=T).y, roll.y, atol=1e-9)


def test_goal_change_while_running_follows_the_moving_goal_closed_form() -> None:
    """Analytic: after ``set_goal`` at t_c, ``g~(t) = g' + (g~(t_c) - g') e^{-a (t - t_c)/tau}``,
    without a jump in acceleration, and the new goal is reached."""
    t = np.linspace(0.0, T, 801)
    y = np.column_stack([0.2 + 0.3 * np.sin(0.5 * np.pi * t / T) ** 2,
                         -0.1 + 0.2 * (t / T) ** 2 * (3 - 2 * t / T)])
    dmp = DMP(2).fit(t, y)
    st = dmp.stepper()
    dt = 0.01
    acc = []
    for _ in range(60):
        st.advance(dt)
        acc.append(list(st.ydd))
    g_c = np.array(st.goal_signal)
    new = dmp.goal + np.array([0.05, -0.04])
    st.set_goal(new)
    np.testing.assert_allclose(st.goal_signal, g_c, atol=1e-15)  # no jump of g~
    errs = []
    for k in range(1, 400):
        st.advance(dt)
        acc.append(list(st.ydd))
        want = new + (g_c - new) * math.exp(-dmp.alpha_goal * k * dt / dmp.tau)
        errs.append(np.abs(np.array(st.goal_signal) - want).max())
    assert max(errs) < 1e-12
    a = np.array(acc)
    jumps = np.abs(np.diff(a, axis=0))
    # the tick of the change is no rougher than the motion's own tick-to-tick changes
    assert jumps[59:61].max() < 1.5 * jumps[:59].max()
    np.testing.assert_allclose(st.y, new, atol=1e-3 * np.ptp(y))


def test_phase_stopping_slows_the_phase_exactly_by_the_tracking_error() -> None:
    """Ijspeert et al. (2013): ``tau ds/dt = -alpha s / (1 + alpha_px |e|^2)``; with a
    constant tracking error the phase runs ``1 + alpha_px |e|^2`` times slower, and the
    DMP stays on its nominal path at that phase."""
    t = np.linspace(0.0, T, 801)
    y = np.column_stack([np.sin(np.pi * t / (2 * T)), t / T])
    dmp = DMP(2).fit(t, y)
    ref = dmp.rollout(0.001, t_end=T)
    st = dmp.stepper()
    st.closed_loop(alpha_px=400.0)
    e = np.array([0.03, -0.04])  # |e| = 0.05: 1 + 400 * 0.0025 = 2
    for _ in range(100):
        st.advance(0.01, measured=list(np.array(st.y) + e))
    assert st.progress == pytest.approx(0.5 / T, rel=1e-12)  # 1 s of wall clock, half speed
    want = [np.interp(st.sigma, ref.t, ref.y[:, j]) for j in range(2)]
    np.testing.assert_allclose(st.y, want, atol=1e-4)
    assert st.step(0.01, measured=list(np.array(st.y) + e)).speed == pytest.approx(0.5)
    # no error: full speed again
    for _ in range(10):
        st.advance(0.01, measured=list(st.y))
    assert st.step(0.01, measured=list(st.y)).speed == 1.0


def test_closed_loop_step_from_the_measured_state() -> None:
    """movement_primitives' ``step(y, yd)``: the integration restarts from the measured
    state and converges back to the goal (w = 0: the closed form from that state)."""
    dmp = _free()
    st = dmp.stepper()
    for _ in range(50):
        st.advance(0.01)
    y_meas, yd_meas = [0.3, 0.0], [0.1, -0.2]
    st.set_state(y_meas, yd_meas)
    assert st.y == y_meas and st.yd == yd_meas
    # from there on the closed form of the linear system, restarted at t = 0.5 s
    sol = solve_ivp(lambda t, x: np.r_[x[2:], (dmp.K * (dmp.goal_signal([t])[0] - x[:2])
                                               - dmp.D * T * x[2:]) / T**2],
                    (0.5, 3.5), np.r_[y_meas, yd_meas], t_eval=0.5 + 0.01 * np.arange(1, 301),
                    method="DOP853", rtol=1e-11, atol=1e-12)
    got = np.array([st.step(0.01).y for _ in range(300)])
    np.testing.assert_allclose(got, sol.y[:2].T, atol=2e-5)


def test_hoffmann_term_matches_an_independent_writing_of_the_paper() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        y, yd, o = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        d = o - y
        phi = np.arccos(d @ yd / np.linalg.norm(d) / np.linalg.norm(yd))
        axis = np.cross(d, yd)
        rot = Rotation.from_rotvec(0.5 * np.pi * axis / np.linalg.norm(axis))
        tau = rng.uniform(0.5, 3.0)
        want = 1000.0 * rot.apply(yd) * phi * np.exp(-20.0 / np.pi * phi) / tau
        np.testing.assert_allclose(hoffmann_acceleration(y, yd, o, tau), want, atol=1e-9)
    # 2-D: the same as the 3-D term in the plane
    y2, v2, o2 = np.array([0.0, 0.0]), np.array([1.0, 0.1]), np.array([0.5, 0.2])
    np.testing.assert_allclose(hoffmann_acceleration(y2, v2, o2, 1.0),
                               hoffmann_acceleration(np.r_[y2, 0], np.r_[v2, 0], np.r_[o2, 0],
                                                     1.0)[:2], atol=1e-12)


def test_obstacle_avoidance_steers_around_and_solves_the_coupled_equations() -> None:
    """A straight 2-D reach through a point obstacle: without the coupling it passes
    through it, with Hoffmann et al.'s term it goes around; the stepper's coupled
    integration agrees with DOP853 on (A10) plus the term."""
    dmp = _free()
    dmp.configure(start=[0.0, 0.0], goal=[1.0, 0.0])
    obstacle = np.array([0.5, 0.01])
    free = dmp.stepper()
    path_free = np.array([free.step(0.01).y for _ in range(300)])
    st = dmp.stepper()
    st.add_coupling(ObstacleAvoidance([obstacle]))
    path = np.array([st.step(0.01).y for _ in range(300)])
    assert np.linalg.norm(path_free - obstacle, axis=1).min() < 0.011
    assert np.linalg.norm(path - obstacle, axis=1).min() > 0.03
    np.testing.assert_allclose(path[-1], dmp.goal, atol=5e-3)  # (w = 0 lags at 1.5 tau)
    # the same equations integrated independently
    tau, k, d = dmp.tau, dmp.K, dmp.D

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        y, v = x[:2], x[2:]
        gt = dmp.goal_signal([t])[0]
        acc = (k * (gt - y) - d * tau * v) / tau**2 + hoffmann_acceleration(y, v, obstacle, tau)
        return np.r_[v, acc]

    sol = solve_ivp(rhs, (0.0, 3.0), np.r_[dmp.start, 0.0, 0.0], t_eval=0.01 * np.arange(1, 301),
                    method="DOP853", rtol=1e-10, atol=1e-12, max_step=1e-3)
    assert np.abs(sol.y[:2].T - path).max() < 2e-3  # the term is held over 1 ms sub-steps


def test_a_user_coupling_callback() -> None:
    """A constant acceleration ``c`` shifts the rest point by ``tau^2 c / K`` (A10)."""
    dmp = _free()
    st = dmp.stepper()
    calls = []

    def push(t: float, y: np.ndarray, yd: np.ndarray, tau: float) -> np.ndarray:
        calls.append(t)
        return np.array([0.2, -0.1])

    st.add_coupling(push)
    for _ in range(800):
        st.advance(0.01)
    np.testing.assert_allclose(st.y, dmp.goal + T**2 * np.array([0.2, -0.1]) / dmp.K,
                               atol=1e-6)
    assert calls and calls[0] == pytest.approx(0.01)
    st.clear_couplings()
    st.add_coupling(lambda t, y, yd, tau: np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="finite"):
        st.advance(0.01)
