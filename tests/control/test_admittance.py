"""Admittance force control (A14-A15): sign, dynamics, sensor handling, bounds."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.control import AdmittanceController, AdmittanceGains, ForceStatus

F_D = np.array([0.0, 0.0, 20.0])


def _run(ctrl, force_of_offset, T=3.0, dt=0.01, sensor_dt=0.02, F_d=F_D):
    """Close the loop on a model environment: F_r = force_of_offset(Δx), sampled at 50 Hz."""
    seq, t_next, out = 0, 0.0, []
    for k in range(int(round(T / dt))):
        t = k * dt
        if t >= t_next - 1e-12:
            ctrl.observe(t, seq, force_of_offset(ctrl.offset))
            seq += 1
            t_next += sensor_dt
        out.append(ctrl.step(t, dt, F_d)[2])
    return np.array(out)


def test_too_much_force_backs_off_too_little_closes_in():
    for measured, sign in ((30.0, -1), (10.0, +1)):
        c = AdmittanceController()
        c.observe(0.0, 0, [0.0, 0.0, measured])
        for k in range(10):
            c.step(0.01 * k, 0.01, F_D)
        assert np.sign(c.offset[2]) == sign
        assert c.offset[0] == c.offset[1] == 0.0      # inactive axes stay still


def test_closed_loop_force_settles_where_the_analytic_equilibrium_is():
    """Box + hand as a spring: F_r = k (x0 + Δx).  Equilibrium of (A14):
    0 = -K_p Δx - K_f (k (x0 + Δx) - F_d)  =>  Δx* = K_f (F_d - k x0) / (K_p + K_f k)."""
    k, x0 = 2000.0, 0.012            # N/m; the DMP path squeezes 12 mm: 24 N
    g = AdmittanceGains(K_p=[0, 0, 4.0], K_v=[0, 0, 25.0], K_f=[0, 0, 0.05])
    c = AdmittanceController(g, filter_hz=20.0)
    out = _run(c, lambda off: np.array([0.0, 0.0, k * (x0 + off[2])]), T=6.0)
    expected = 0.05 * (20.0 - k * x0) / (4.0 + 0.05 * k)
    assert out[-1] == pytest.approx(expected, rel=2e-3)
    F_end = k * (x0 + out[-1])
    assert abs(F_end - 20.0) < abs(k * x0 - 20.0) * 0.05   # error cut by 20x at least


def test_step_response_matches_the_second_order_solution():
    """Constant force error e: Δx(t) of Δx'' = -K_p Δx - K_v Δx' - K_f e from rest."""
    Kp, Kv, Kf, e = 16.0, 10.0, 0.01, 5.0
    g = AdmittanceGains(K_p=[0, 0, Kp], K_v=[0, 0, Kv], K_f=[0, 0, Kf])
    c = AdmittanceController(g, max_offset=1.0)
    dt = 0.001
    c.observe(0.0, 0, F_D + [0, 0, e])
    xs = []
    for k in range(2000):
        c._t_sample = k * dt          # a sensor that keeps up, same force
        xs.append(c.step(k * dt, dt, F_D)[2])
    t = (np.arange(2000) + 1) * dt
    # roots of s^2 + Kv s + Kp: -2 and -8
    x_inf = -Kf * e / Kp
    r1, r2 = -2.0, -8.0
    ref = x_inf * (1 - (r2 * np.exp(r1 * t) - r1 * np.exp(r2 * t)) / (r2 - r1))
    np.testing.assert_allclose(xs, ref, atol=2e-3 * abs(x_inf))


def test_samples_are_held_between_updates_and_filtered_once():
    c = AdmittanceController(filter_hz=5.0)
    assert c.observe(0.00, 0, [0, 0, 10.0])
    assert not c.observe(0.01, 0, [0, 0, 99.0])      # same seq: the held sample
    assert c.force[2] == 10.0
    assert c.observe(0.02, 1, [0, 0, 20.0])
    a = 1 - np.exp(-2 * np.pi * 5.0 * 0.02)
    assert c.force[2] == pytest.approx(10.0 + a * 10.0)


def test_stale_then_missing_sensor_holds_then_stops():
    c = AdmittanceController(stale_after=0.1, stop_after=0.5)
    assert c.step(0.0, 0.01, F_D)[2] == 0.0 and c.status is ForceStatus.NO_SAMPLE
    c.observe(0.0, 0, [0, 0, 30.0])
    for k in range(5):
        c.step(0.01 * k, 0.01, F_D)
    assert c.status is ForceStatus.OK
    held = c.step(0.15, 0.01, F_D)
    assert c.status is ForceStatus.STALE
    np.testing.assert_array_equal(c.step(0.3, 0.01, F_D), held)   # held, not integrating
    c.step(0.6, 0.01, F_D)
    assert c.status is ForceStatus.STOP


def test_non_finite_samples_are_never_used():
    c = AdmittanceController()
    c.observe(0.0, 0, [0, 0, 20.0])
    assert not c.observe(0.02, 1, [0, 0, np.nan])
    assert not c.observe(0.04, 2, [np.inf, 0, 0])
    assert c.force[2] == 20.0
    out = c.step(0.05, 0.01, F_D)
    assert np.all(np.isfinite(out))


def test_offset_is_bounded_without_wind_up():
    c = AdmittanceController(max_offset=0.01)
    c.observe(0.0, 0, [0, 0, 200.0])                 # far too much force: back off hard
    t = 0.0
    for k in range(300):
        t = 0.01 * k
        c._t_sample = t
        c.step(t, 0.01, F_D)
    assert c.offset[2] == pytest.approx(-0.01) and c.saturated[2]
    # the error reverses: the offset leaves the bound at once (no stored wind-up)
    c.observe(t, 1, [0, 0, 0.0])
    c.force[:] = [0, 0, 0.0]
    c._t_sample = t + 0.01
    c.step(t + 0.01, 0.01, F_D)
    c._t_sample = t + 0.02
    c.step(t + 0.02, 0.01, F_D)
    assert c.offset[2] > -0.01


def test_world_offset_rotates_the_squeeze_axis():
    c = AdmittanceController()
    c.offset[:] = [0, 0, 0.004]
    R = np.array([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]])   # z_force -> x_world
    np.testing.assert_allclose(c.world_offset(R), [0.004, 0, 0])


def test_bad_gains_and_settings_are_clear_errors():
    with pytest.raises(ValueError, match="K_v"):
        AdmittanceGains(K_v=[0, 0, -1.0])
    with pytest.raises(ValueError, match="stale_after"):
        AdmittanceController(stale_after=1.0, stop_after=0.5)


def test_expected_force_rate_is_fed_forward():
    """A ramp of F_d moves the offset at F_d'/k_ff at once, before any error builds."""
    c = AdmittanceController(rate_stiffness=500.0)
    c.observe(0.0, 0, [0, 0, 20.0])
    c.step(0.0, 0.01, F_D)                              # no error, no rate yet
    c._t_sample = 0.01
    c.step(0.01, 0.01, F_D + [0, 0, 1.0])               # F_d up 1 N in 10 ms: 100 N/s
    # state velocity from the 1 N error over one tick, plus the feed-forward 100/500 m/s
    expected = c.gains.K_f[2] * 1.0 * 0.01 + 100.0 / 500.0
    assert c.rate[2] == pytest.approx(min(expected, c.max_rate))
    off = AdmittanceController(rate_stiffness=None)
    off.observe(0.0, 0, [0, 0, 20.0])
    off.step(0.0, 0.01, F_D)
    off._t_sample = 0.01
    off.step(0.01, 0.01, F_D + [0, 0, 1.0])
    assert off.rate[2] == pytest.approx(off.gains.K_f[2] * 0.01)


def test_pad_closes_in_gently_until_it_touches():
    """Far below the expected force (no contact yet) the offset moves at most at
    ``approach_rate``; in contact, at most ``max_rate``; the state does not wind up."""
    c = AdmittanceController(approach_rate=0.02, max_rate=0.1, max_offset=1.0)
    c.observe(0.0, 0, [0, 0, 0.0])                      # nothing touched yet
    for k in range(200):
        c._t_sample = 0.01 * k
        c.step(0.01 * k, 0.01, F_D)
    assert c.rate[2] == pytest.approx(0.02) and abs(c.velocity[2]) <= 0.02 + 1e-12
    c.observe(2.0, 1, [0, 0, 12.0])                    # now touching (> 50 % of 20 N)
    c.force[:] = [0, 0, 12.0]
    for k in range(200):
        c._t_sample = 2.0 + 0.01 * k
        c.step(2.0 + 0.01 * k, 0.01, F_D)
    assert 0.02 < c.rate[2] <= 0.1 + 1e-12


def test_gain_scale_makes_a_heavier_virtual_mass():
    a, b = AdmittanceController(), AdmittanceController()
    for c in (a, b):
        c.observe(0.0, 0, [0, 0, 25.0])
    a.step(0.0, 0.01, F_D)
    b.step(0.0, 0.01, F_D, gain_scale=0.5)
    assert b.velocity[2] == pytest.approx(0.5 * a.velocity[2]) and a.velocity[2] < 0


def test_rate_is_zero_while_holding():
    c = AdmittanceController()
    c.observe(0.0, 0, [0, 0, 30.0])
    c.step(0.0, 0.01, F_D)
    assert c.rate[2] != 0.0
    c.step(0.3, 0.01, F_D)                              # stale: held
    assert c.status is ForceStatus.STALE and np.all(c.rate == 0.0)


def test_new_bounds_are_checked():
    with pytest.raises(ValueError, match="approach_rate"):
        AdmittanceController(approach_rate=0.2, max_rate=0.1)
    with pytest.raises(ValueError, match="rate_stiffness"):
        AdmittanceController(rate_stiffness=0.0)
    with pytest.raises(ValueError, match="contact_fraction"):
        AdmittanceController(contact_fraction=1.0)


def _follow(gains: AdmittanceGains, v: float, k: float = 500.0, T: float = 6.0,
            dt: float = 0.01) -> np.ndarray:
    """A partner who gives way at ``v`` (m/s): F_r = k (x0 + Δx - v t), sampled at
    50 Hz; returns the force error F_r - F_d of each sample."""
    c = AdmittanceController(gains, max_offset=1.0)
    x0 = F_D[2] / k
    errs, seq = [], 0
    for i in range(int(round(T / dt))):
        t = i * dt
        if i % 2 == 0:
            F_r = k * (x0 + c.offset[2] - v * t)
            c.observe(t, seq, [0.0, 0.0, F_r])
            errs.append(F_r - F_D[2])
            seq += 1
        c.step(t, dt, F_D)
    return np.array(errs)


def test_integral_action_removes_the_standing_error_of_following_a_yielding_partner():
    """(A14) alone follows a partner giving way at v with the error K_v v / K_f
    (K_p = 0); K_i's integral drives it to zero."""
    v, Kv, Kf = 0.03, 20.0, 0.6
    plain = AdmittanceGains(K_p=[0, 0, 0.0], K_v=[0, 0, Kv], K_f=[0, 0, Kf])
    with_i = AdmittanceGains(K_p=[0, 0, 0.0], K_v=[0, 0, Kv], K_f=[0, 0, Kf], K_i=[0, 0, 3.0])
    e_plain, e_int = _follow(plain, v), _follow(with_i, v)
    assert e_plain[-50:].mean() == pytest.approx(-Kv * v / Kf, rel=0.05)   # -1 N: too little
    assert np.abs(e_int[-50:]).max() < 0.05 * abs(e_plain[-50:].mean())
    assert np.abs(e_int).max() <= np.abs(e_plain).max() + 1e-9      # no overshoot beyond it


def test_the_integral_accumulates_only_when_asked_and_stops_at_the_offset_bound():
    g = AdmittanceGains(K_i=[0, 0, 3.0])
    off = AdmittanceController(g)
    ref = AdmittanceController(AdmittanceGains())
    for c, integrate in ((off, False), (ref, True)):
        c.observe(0.0, 0, [0.0, 0.0, 10.0])
        for i in range(50):
            c._t_sample = 0.01 * i
            c.step(0.01 * i, 0.01, F_D, integrate=integrate)
    assert np.all(off.integral == 0.0)
    np.testing.assert_array_equal(off.offset, ref.offset)      # then it is (A14) exactly
    c = AdmittanceController(g, max_offset=0.005)
    c.observe(0.0, 0, [0.0, 0.0, 10.0])                        # 10 N too little: closes in
    held = None
    for i in range(300):
        c._t_sample = 0.01 * i
        c.step(0.01 * i, 0.01, F_D)
        if c.saturated[2] and held is None:
            held = c.integral.copy()
    assert held is not None and c.offset[2] == pytest.approx(0.005)
    np.testing.assert_array_equal(c.integral, held)            # no wind-up at the bound
    assert abs(c.integral[2]) <= g.integral_limit


def test_a_bad_integral_limit_is_refused():
    with pytest.raises(ValueError, match="integral_limit"):
        AdmittanceGains(integral_limit=0.0)
    with pytest.raises(ValueError, match="K_i"):
        AdmittanceGains(K_i=[0, 0, -1.0])
