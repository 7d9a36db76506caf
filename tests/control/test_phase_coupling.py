"""The partner's pace (wbc.control.phase_coupling): phase stopping on the shear
the F/T feels along the carry, against its closed form."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.control.phase_coupling import PartnerPacing

SQUEEZE = np.array([1.0, 0.0, 0.0])      # the squeeze axis (world x)
ALONG = np.array([0.0, 0.05, 0.0])       # the carry's path velocity (m/s, world y)


def test_a_constant_shear_against_the_carry_settles_on_the_closed_form():
    for e in (0.5, 1.5, 3.0, 7.0):
        for band in (0.0, 1.5):
            p = PartnerPacing(shear_scale=3.0, time_constant=0.1, deadband=band)
            for _ in range(400):
                r = p.step(np.array([2.0, -e, -4.9]), ALONG, SQUEEZE, 0.01)
            assert p.shear == pytest.approx(e)
            assert r == pytest.approx(1.0 / (1.0 + (max(e - band, 0.0) / 3.0) ** 2), rel=1e-9)
    assert PartnerPacing(shear_scale=3.0, deadband=1.5).target(4.5) == pytest.approx(0.5)
    assert PartnerPacing(deadband=1.5).target(1.5) == 1.0     # inside the band: full pace


def test_the_factor_follows_a_first_order_filter():
    p = PartnerPacing(shear_scale=2.0, time_constant=0.2, deadband=0.0)
    target = 1.0 / (1.0 + (4.0 / 2.0) ** 2)
    r, dt = 1.0, 0.01
    for _ in range(30):
        r += dt / (0.2 + dt) * (target - r)
        assert p.step(np.array([0.0, -4.0, 0.0]), ALONG, SQUEEZE, dt) == pytest.approx(r)
    assert PartnerPacing(time_constant=0.0).step(np.array([0.0, -4.5, 0.0]), ALONG, SQUEEZE,
                                                 0.01) == pytest.approx(0.5)


@pytest.mark.parametrize("force, velocity", [
    ([0.0, 4.0, 0.0], ALONG),                      # the partner pushes ahead: not faster
    ([-15.0, 0.0, 0.0], ALONG),                    # the squeeze itself
    ([0.0, 0.0, -9.0], ALONG),                     # the box's weight
    ([0.0, -5.0, 0.0], [0.0, 0.0, 0.0]),           # the phase at rest
    ([0.0, -5.0, 0.0], [0.04, 0.0, 0.05]),         # a path along the squeeze axis and up
])
def test_no_slowing_without_a_shear_against_the_carry(force, velocity):
    p = PartnerPacing()
    for _ in range(100):
        assert p.step(np.array(force), np.array(velocity), SQUEEZE, 0.01) == 1.0
    assert p.shear == 0.0


def test_only_the_horizontal_path_across_the_squeeze_axis_sets_the_direction():
    """A path rising and closing in as it goes sideways: the shear is the force
    along its horizontal part across the squeeze axis, however the squeeze axis
    is turned in the horizontal plane."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        a = rng.uniform(-np.pi, np.pi)
        n = np.array([np.cos(a), np.sin(a), 0.0])
        side = np.array([-np.sin(a), np.cos(a), 0.0])
        v = 0.07 * side + rng.uniform(-0.05, 0.05) * n + np.array([0.0, 0.0, 0.04])
        F = rng.normal(0.0, 5.0, 3)
        expected = max(0.0, -float(F @ side) * np.sign(0.07))
        assert PartnerPacing.shear_against(F, v, n) == pytest.approx(expected)


def test_a_faulty_force_holds_the_factor_and_bad_settings_are_refused():
    p = PartnerPacing(time_constant=0.0)
    r = p.step(np.array([0.0, -3.0, 0.0]), ALONG, SQUEEZE, 0.01)
    assert p.step(np.array([np.nan, 0.0, 0.0]), ALONG, SQUEEZE, 0.01) == r
    for kw in ({"shear_scale": 0.0}, {"shear_scale": float("nan")}, {"time_constant": -0.1},
               {"deadband": -1.0}, {"deadband": float("inf")}):
        with pytest.raises(ValueError):
            PartnerPacing(**kw)
