"""Shared helpers of the transport tests: a clear world and the teacher's stage."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import ROOT


def clear_scenario(**changes):
    """The default scenario without obstacles and camera (fast worlds)."""
    from wbc.world.scenario import load_scenario

    sc = load_scenario(ROOT / "scenarios" / "default.yaml")
    sc.obstacles = []
    sc.camera.enabled = False
    for k, v in changes.items():
        setattr(sc, k, v)
    return sc


@pytest.fixture()
def carry_setup():
    """``make(scenario) -> (world, stack, stage)``: a world, the paper's stack and
    the teacher's stage from the EE's start (closed at teardown)."""
    from wbc.stack import load_stack
    from wbc.transport.teach import TeacherStage, TeacherStyle
    from wbc.world.box import slip_threshold
    from wbc.world.world import World

    worlds = []

    def make(sc=None):
        sc = sc or clear_scenario()
        world = World(sc, camera=False)
        worlds.append(world)
        stack = load_stack(ROOT / "tasks" / "avoid.yaml")
        stack.robot.update(world.robot.joint_state().q)
        start = stack.robot.ee_pose().translation.copy()
        style = TeacherStyle(pace=1.0, delay=0.0, wander=np.zeros(3), grip=1.0)
        stage = TeacherStage(start, np.asarray(sc.carry.displacement), sc.carry.duration,
                             slip_threshold(sc.box.mass, sc.box.friction), style)
        return world, stack, stage

    yield make
    for w in worlds:
        w.close()
