"""The partner's noise processes (wbc/world/noise.py): tremor and postural drift."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.world.noise import SlowDrift, Tremor


def test_tremor_is_narrow_band_at_its_frequency():
    rng = np.random.default_rng(0)
    tr = Tremor(10.0, 0.004, rng)
    x = np.array([tr.step() for _ in range(50000)])
    assert x.std() == pytest.approx(1.0, rel=0.1)
    f = np.fft.rfftfreq(len(x), 0.004)
    P = np.abs(np.fft.rfft(x)) ** 2
    assert 9.0 < f[np.argmax(P)] < 11.0
    assert P[(f > 8) & (f < 12)].sum() / P.sum() > 0.6


def test_the_postural_drift_is_slow_with_its_stationary_spread():
    """The drift keeps the OU process's stationary std ``sigma`` (rescaled for the
    lag) and moves at ``sigma / sqrt(tau * smoothing)`` (the variance of the
    lagged process's rate, integrated over its spectrum), where the plain OU
    process's rate is white: its increments over a step ``dt`` are ``sigma
    sqrt(2 (1 - exp(-dt / tau)))``, ~``sigma sqrt(2 dt / tau)``."""
    sigma, tau, smoothing, dt, n = 0.006, 2.0, 0.5, 0.01, 400
    d = SlowDrift(sigma, tau, smoothing, dt, np.random.default_rng(3), n)
    for _ in range(int(5 * tau / dt)):              # reach the stationary spread
        d.step()
    x = np.array([d.step() for _ in range(int(4 * tau / dt))])      # (steps, n)
    assert x.std() == pytest.approx(sigma, rel=0.05)
    v = np.diff(x, axis=0) / dt
    assert np.sqrt(np.mean(v ** 2)) == pytest.approx(sigma / np.sqrt(tau * smoothing), rel=0.05)
    plain = SlowDrift(sigma, tau, 0.0, dt, np.random.default_rng(3), n)   # no lag: OU
    y = np.array([plain.step() for _ in range(int(2 * tau / dt))])
    step = np.sqrt(np.mean(np.diff(y, axis=0) ** 2))
    assert step == pytest.approx(sigma * np.sqrt(2.0 * (1.0 - np.exp(-dt / tau))), rel=0.05)
    assert step / dt > 5.0 * np.sqrt(np.mean(v ** 2))   # the OU process is far rougher
