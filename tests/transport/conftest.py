"""Shared helpers of the transport tests: a clear world and the teacher's stage."""

from __future__ import annotations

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
    from wbc.transport.teach import TeacherStage
    from wbc.world.world import World

    worlds = []

    def make(sc=None):
        sc = sc or clear_scenario()
        world = World(sc, camera=False)
        worlds.append(world)
        stack = load_stack(ROOT / "tasks" / "avoid.yaml")
        stage = TeacherStage.from_scenario(sc, stack.robot, world.robot.joint_state().q)
        return world, stack, stage

    yield make
    for w in worlds:
        w.close()
