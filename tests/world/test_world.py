"""The World: clocks of its services, determinism, the default carry."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest


def test_same_seed_same_world_other_seed_other_world(make_world):
    def run(seed: int, partner_seed: int):
        w = make_world(seed=seed, partner={"seed": partner_seed})
        w.robot.clock.sleep_until(1.2)
        return w.truth.history(), w.robot.wrench().force

    h1, f1 = run(0, 1)
    h2, f2 = run(0, 1)
    h3, f3 = run(5, 2)
    assert np.array_equal(h1["pad_force"], h2["pad_force"]) and np.array_equal(f1, f2)
    assert not np.array_equal(f1, f3)
    assert not np.allclose(h1["intended_force"], h3["intended_force"])


def test_services_run_on_their_clocks(make_world):
    world = make_world(camera_on=True, visual_meshes=False, camera={"width": 32, "height": 24})
    world.robot.clock.sleep_until(0.5)
    h = world.truth.history()
    assert np.allclose(np.diff(h["t"]), 0.02)               # the F/T rate, 50 Hz
    assert world.camera.seq == 15                            # 0 .. 0.5 s at 30 Hz
    assert world._actor_every * world.dt == pytest.approx(0.004)
    assert world.time == pytest.approx(0.5) and world.data.time == pytest.approx(0.5)


def test_the_default_carry_runs_and_is_held(make_world, tracker, default_dict):
    world = make_world(obstacles=default_dict["obstacles"])
    sc = world.scenario
    tr = tracker(world, sc.carry.displacement, sc.carry.start_time, sc.carry.duration)
    tr.run(4.5)
    ev = [e.kind for e in world.truth.events]
    assert ev[:2] == ["grasp", "lift"] and "drop" not in ev and "crush" not in ev
    h = world.truth.history()
    assert np.all(h["pad_force"][h["t"] > 2.0] > world.truth.slip_threshold)
    rise = h["box_pos"][-1] - h["box_pos"][0]
    assert rise[2] > 0.05


def test_the_world_exports_to_mjcf(make_world):
    world = make_world()
    m = mujoco.MjModel.from_xml_string(world.to_xml())
    assert m.nbody == world.model.nbody and m.nu == world.model.nu
