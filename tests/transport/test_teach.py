"""Teaching in the world (wbc.transport.teach): the teacher's grip and lift, and
recorded demonstrations."""

from __future__ import annotations

import numpy as np
import pytest

from tests.transport.conftest import clear_scenario
from wbc.transport.teach import TeacherGrip, TeacherStage, TeacherStyle


def _stage(style=None, grip=None):
    style = style or TeacherStyle(pace=1.0, delay=0.0, wander=np.array([0.0, 0.003, 0.0]),
                                  grip=1.0)
    return TeacherStage(np.zeros(3), np.array([0.05, 0.25, 0.15]), 6.0, 8.0, style,
                        grip or TeacherGrip())


def test_grip_firms_up_from_hold_to_carry():
    g = TeacherGrip()
    assert g.factor(0.0) == g.hold and g.factor(g.delay) == g.hold
    assert g.factor(g.delay + g.rise) == pytest.approx(g.carry)
    f = [g.factor(t) for t in np.linspace(0.0, 5.0, 200)]
    assert np.all(np.diff(f) >= -1e-12)


def test_teacher_path_lifts_first_and_ends_at_the_displacement():
    st = _stage()
    dt = 0.01
    samples = [st.step(dt) for _ in range(int(7.0 / dt))]
    pos = np.array([s.position for s in samples])
    vel = np.array([s.velocity for s in samples])
    t = np.array([s.t for s in samples])
    # the velocity is the derivative of the position (central differences)
    np.testing.assert_allclose(vel[1:-1], (pos[2:] - pos[:-2]) / (2 * dt), atol=2e-4)
    # the prompt lift: at lift_time the box is up by ~lift, far above the bare carry
    k = int(np.argmin(abs(t - st.grip.lift_time)))
    assert pos[k, 2] > 0.8 * st.grip.lift
    np.testing.assert_allclose(pos[-1], st.d, atol=1e-9)   # the lift is absorbed by the end
    force = np.array([s.force for s in samples])
    assert force[0] == pytest.approx(8.0 * st.grip.hold)
    assert force[-1] == pytest.approx(8.0 * st.grip.carry)


def test_bad_grip_settings_are_rejected():
    with pytest.raises(ValueError):
        TeacherGrip(hold=0.0)
    with pytest.raises(ValueError):
        TeacherGrip(rise=0.0)


def test_a_recorded_demonstration_is_at_50_hz_from_the_cue(tmp_path):
    from wbc.learning import load_demo
    from wbc.transport.teach import teach_carry
    from wbc.world.box import slip_threshold

    sc = clear_scenario()
    sc.carry.duration = 2.0                  # a short carry keeps the test quick
    grip = TeacherGrip(delay=0.3, rise=1.0)
    demos = teach_carry(sc, 1, seed=3, grip=grip, settle=0.3, out_dir=tmp_path)
    d = demos[0]
    assert d.t[0] == 0.0
    np.testing.assert_allclose(np.diff(d.t), 0.02, atol=1e-9)
    thr = slip_threshold(sc.box.mass, sc.box.friction)
    style = 0.92, 1.08                        # the teacher's own squeeze, +-8 %
    assert style[0] * 0.85 * grip.hold * thr < d.force[5] < style[1] * 1.15 * grip.hold * thr
    assert style[0] * 0.85 * grip.carry * thr < d.force[-1] < style[1] * 1.15 * grip.carry * thr
    disp = d.position[-1] - d.position[0]
    np.testing.assert_allclose(disp, sc.carry.displacement, atol=0.02)
    again = load_demo(tmp_path / "demo_0.csv")
    np.testing.assert_allclose(again.force, d.force, atol=1e-6)
