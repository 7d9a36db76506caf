"""The box is held only by friction: slip threshold m g / (2 mu), events recorded."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.world.box import slip_threshold

LIFT = {"start_time": 0.8, "duration": 1.5, "displacement": [0.0, 0.1, 0.12]}


def lift_world(make_world, factor: float, interference=None, **over):
    """The ideal partner squeezes with ``factor`` x the slip threshold; the carry
    lifts the box 12 cm (and 10 cm sideways) from its stand."""
    return make_world(
        partner={"ideal": True, "params": {"grip_margin": factor - 1.0},
                 "interference": interference or []},
        carry=LIFT, **over)


def kinds(world) -> list[str]:
    return [e.kind for e in world.truth.events]


def test_slip_threshold_formula():
    assert slip_threshold(1.0, 0.6, 9.81) == pytest.approx(8.175)
    assert slip_threshold(2.0, 0.5, 9.81) == pytest.approx(19.62)


def test_squeeze_of_1_5x_threshold_lifts_and_carries_the_box(make_world, tracker):
    world = lift_world(make_world, 1.5)
    z0 = world.truth.box_pose()[0][2]
    gap = []
    tr = tracker(world, LIFT["displacement"], LIFT["start_time"], LIFT["duration"])
    tr.run(3.3, each=lambda t: gap.append(world.truth.box_pose()[0] - world.truth.pad_pose()[0]))
    ev = kinds(world)
    assert "grasp" in ev and "lift" in ev
    assert "slip" not in ev and "drop" not in ev and "crush" not in ev
    assert world.truth.box_pose()[0][2] - z0 == pytest.approx(0.12, abs=0.01)
    gap = np.array(gap)
    assert np.ptp(gap, axis=0).max() < 0.005          # the box rode on the pad
    s = world.truth.squeeze()
    assert s.pad == pytest.approx(1.5 * world.truth.slip_threshold, rel=0.1)
    assert world.monitor.slip < 0.005


def test_squeeze_of_0_7x_threshold_lets_the_box_fall(make_world, tracker):
    world = lift_world(make_world, 0.7)
    z0 = world.truth.box_pose()[0][2]
    tr = tracker(world, LIFT["displacement"], LIFT["start_time"], LIFT["duration"])
    tr.run(3.3)
    ev = kinds(world)
    assert "grasp" in ev and "slip" in ev and "drop" in ev
    assert world.truth.events.first("slip").time < world.truth.events.first("drop").time
    assert world.truth.box_pose()[0][2] < z0 + 0.02          # never carried up


def test_easing_off_to_0_7x_in_the_air_drops_the_box(make_world, tracker):
    thr = slip_threshold(1.0, 0.6, 9.81)
    ease = [{"start": 2.6, "delta": -0.8 * thr, "rise": 0.3, "hold": 10.0}]
    world = lift_world(make_world, 1.5, interference=ease)
    tr = tracker(world, LIFT["displacement"], LIFT["start_time"], LIFT["duration"])
    tr.run(4.0)
    drop = world.truth.events.first("drop")
    assert world.truth.events.first("lift").time < 2.6
    assert drop is not None and 2.6 < drop.time < 3.6
    assert world.truth.box_pose()[0][2] < world.scenario.floor_z + 0.2   # on the floor


def test_pressing_too_hard_is_a_crush_event(make_world, tracker):
    world = lift_world(make_world, 1.5, box={"crush_force": 25.0},
                       interference=[{"start": 0.3, "delta": 20.0, "rise": 0.2, "hold": 0.3}])
    tracker(world, [0, 0, 0], 10.0, 1.0).run(1.6)
    crush = world.truth.events.first("crush")
    end = world.truth.events.first("crush_end")
    assert crush is not None and crush.detail["force"] > 25.0
    assert end is not None and end.time > crush.time and end.detail["peak"] > 25.0


def test_heavier_box_needs_more_squeeze(make_world, tracker):
    # 2 kg at mu 0.6: threshold 16.4 N; the 1 kg box's 1.5x (12.3 N) is not enough
    world = make_world(box={"mass": 2.0},
                       partner={"ideal": True, "params": {"grip_margin": 12.26 / 16.35 - 1}},
                       carry=LIFT)
    tracker(world, LIFT["displacement"], LIFT["start_time"], LIFT["duration"]).run(3.3)
    assert world.truth.slip_threshold == pytest.approx(16.35, rel=1e-3)
    assert "drop" in kinds(world)


def test_the_holding_contacts_are_compliant_layers_and_the_stand_is_damped(make_world):
    """The pad's and the palms' contacts with the box use ``grip_solref`` (their
    geoms outrank the box), with the box's friction; the stand's ``support_solref``."""
    import mujoco

    world = make_world()
    m, c = world.model, world.scenario.physics.contact
    gid = {n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)
           for n in ("ee_pad", "partner_palm_left", "partner_palm_right", "stand", "box")}
    for n in ("ee_pad", "partner_palm_left", "partner_palm_right"):
        g = gid[n]
        assert m.geom_priority[g] > m.geom_priority[gid["box"]]
        np.testing.assert_allclose(m.geom_solref[g], c.grip_solref)
        assert m.geom_friction[g][0] == pytest.approx(world.scenario.box.friction)
    np.testing.assert_allclose(m.geom_solref[gid["stand"]], c.support_solref)
    np.testing.assert_allclose(m.geom_solref[gid["box"]], c.solref)
    # the stand outranks the box: its own friction (a box on a wooden table), not the
    # box's rubber-like 0.6, and its cardboard bottom as compliant as the pad's layer
    assert m.geom_priority[gid["stand"]] > m.geom_priority[gid["box"]]
    assert c.support_friction == pytest.approx(0.35)
    assert m.geom_friction[gid["stand"]][0] == pytest.approx(0.35)
    assert m.geom_friction[gid["box"]][0] == pytest.approx(world.scenario.box.friction)
    assert c.support_solref[0] == pytest.approx(c.grip_solref[0]) and c.support_solref[1] > 1


def test_a_squeezed_box_never_loses_the_pad_for_a_step(make_world, tracker):
    """Carried up and sideways at 1.5 x the slip threshold, the pad-box contact
    force never vanishes for a physics step (it did with a stiff 0.01 s contact)."""
    import mujoco

    world = lift_world(make_world, 1.5)
    a = world.contacts.a_pad
    forces = []
    orig = mujoco.mj_step

    def step(m, d, n=1):
        for _ in range(n):
            orig(m, d)
            forces.append(float(np.linalg.norm(d.sensordata[a + 1:a + 4])))

    mujoco.mj_step = step
    try:
        tracker(world, LIFT["displacement"], LIFT["start_time"], LIFT["duration"]).run(2.8)
    finally:
        mujoco.mj_step = orig
    f = np.array(forces)[int(0.6 / world.dt):]
    assert f.min() > 0.5 * np.median(f)
    assert "drop" not in kinds(world)
