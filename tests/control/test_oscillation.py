"""The squeeze's oscillation guard (wbc.control.oscillation): its index is the
closed form of an alternation, it lowers the gain at once and gives it back
with its time constant, and the force stage applies it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbc.control.oscillation import OscillationGuard, oscillation_guard


def test_an_alternation_of_amplitude_a_has_the_index_4a_and_halves_the_gain():
    g = OscillationGuard(window=4, index=2.0, floor=0.5, release=1.0)
    for k in range(6):
        g.observe(18.0 + (1.0 if k % 2 else -1.0))          # +-1 N: index 4 N
        gain = g.step(0.02)
    assert g.index == pytest.approx(4.0, abs=1e-12)
    assert gain == pytest.approx(0.5)                       # max(floor, 2 / 4)
    g2 = OscillationGuard(window=4, index=2.0, floor=0.5)   # +-0.6 N: index 2.4, gain 2 / 2.4
    for k in range(6):
        g2.observe(18.0 + (0.6 if k % 2 else -0.6))
    assert g2.step(0.01) == pytest.approx(2.0 / 2.4)


def test_the_gain_is_held_while_it_lasts_and_returns_with_its_time_constant():
    dt, tau = 0.01, 0.8
    g = OscillationGuard(window=4, index=2.0, floor=0.5, release=tau)
    held = []
    for k in range(30):                                      # +-1.5 N: index 6 N, the floor
        g.observe(18.0 + (1.5 if k % 2 else -1.5))
        held.append(g.step(dt))
    assert held[5:] == [0.5] * 25                            # from the window's first index on
    gains = []
    for _ in range(200):                                     # steady: the index falls to 0
        g.observe(18.0)
        gains.append(g.step(dt))
    assert g.index == 0.0
    k0 = next(i for i, x in enumerate(gains) if x > 0.5)     # the release starts ...
    assert k0 <= 6                                           # ... once the index is below
    for a, b in zip(gains[k0:], gains[k0 + 1:], strict=False):  # first order, time constant tau
        assert b == pytest.approx(a + (1.0 - a) * dt / tau, abs=1e-15)
    assert gains[-1] == pytest.approx(1.0 - 0.5 * (1.0 - dt / tau) ** (200 - k0), abs=1e-12)


def test_a_smooth_or_noisy_squeeze_leaves_the_gain_alone():
    rng = np.random.default_rng(0)
    g = OscillationGuard()
    for k in range(500):
        g.observe(14.0 + 4.0 * k / 500 + rng.normal(0.0, 0.2))   # a ramp, 0.2 N noise
        assert g.step(0.01) == 1.0
    assert 0.0 < g.index < 2.0
    g.observe(float("nan"))                                    # skipped, not a NaN index
    assert math.isfinite(g.index) and not g.acting


@pytest.mark.parametrize("kw", [{"window": 2}, {"index": 0.0}, {"floor": 0.0},
                                {"floor": 1.5}, {"release": 0.0}])
def test_bad_settings_are_refused(kw):
    with pytest.raises(ValueError):
        OscillationGuard(**kw)


def test_the_carrys_settings_make_the_guard_or_none_and_a_bad_one_names_its_field():
    from wbc.config.carry import CarryConfig, OscillationConfig
    from wbc.errors import ConfigError

    assert isinstance(oscillation_guard(OscillationConfig()), OscillationGuard)
    assert oscillation_guard(OscillationConfig(enabled=False)) is None
    with pytest.raises((ConfigError, ValueError), match="window"):
        CarryConfig(oscillation={"window": 2})


def test_the_force_stage_scales_the_admittance_by_the_guard_and_says_so_once():
    from wbc.control.admittance import AdmittanceController
    from wbc.interface import WrenchSample
    from wbc.transport.stages import Force
    from wbc.transport.tick import Tick

    class Adm(AdmittanceController):
        def step(self, t, dt, goal, gain_scale=1.0, integrate=True):
            scales.append(gain_scale)
            return super().step(t, dt, goal, gain_scale, integrate)

    scales: list[float] = []
    guard = OscillationGuard(window=4, index=2.0, floor=0.5, release=1.0)
    force = Force(Adm(), 0.01, start_time=0.0, grasp_gain=1.0, grasp_release=0.0, guard=guard)
    said = []
    for k in range(20):
        sq = 18.0 + (1.0 if (k // 2) % 2 else -1.0)             # 50 Hz samples, alternating
        ws = WrenchSample(t=0.02 * (k // 2), seq=k // 2, force=np.array([0.0, 0.0, -sq]),
                          torque=np.zeros(3), frame="pad")
        tick = Tick(k, 20, 0.01 * k, 0.0, None)
        tick.wrench, tick.f_d, tick.R = ws, 18.0, np.eye(3)
        force(tick)
        said += tick.messages
    assert scales[-1] == pytest.approx(0.5)                    # the admittance's scale x 0.5
    assert scales[0] == 1.0
    assert len(said) == 1 and "the squeeze oscillates" in said[0]
