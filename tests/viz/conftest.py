"""Fixtures of the view tests: the robot, a short carry in the world, a replay."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def robot_model():
    from wbc.robot.model import load_robot

    return load_robot(ROOT / "robots" / "baxter.yaml")


@pytest.fixture(scope="session")
def drawing(robot_model):
    from wbc.viz.robot import RobotDrawing

    return RobotDrawing(robot_model)


def make_carry(perception: bool = False, obstacles: bool = True):
    """A carry in the default world without teaching (the teacher's stage drives
    the EE), force control on, the forearm coming at the elbow at 4 s; returns
    ``(world, controller)``."""
    from wbc.config.carry import TEACHING_SAG_GAIN, CarryConfig
    from wbc.control.admittance import AdmittanceController, AdmittanceGains
    from wbc.stack import load_stack
    from wbc.transport.loop import CarryController
    from wbc.transport.sources import TruthObstacles
    from wbc.transport.teach import TeacherStage, TeacherStyle
    from wbc.world.scenario import default_scenario_path, load_scenario
    from wbc.world.world import World

    sc = load_scenario(default_scenario_path())
    sc.camera.enabled = perception
    if not obstacles:
        sc.obstacles = []
    world = World(sc)
    stack = load_stack(ROOT / "tasks" / "avoid.yaml")
    model = stack.robot
    model.update(world.robot.joint_state().q)
    stage = TeacherStage(model.ee_pose().translation.copy(), np.asarray(sc.carry.displacement),
                         sc.carry.duration, 1.6 * world.truth.slip_threshold,
                         TeacherStyle(1.0, 0.0, np.zeros(3), 1.6))
    if perception:
        from wbc.perception.source import PerceptionSource

        source = PerceptionSource.from_config(world.robot, model,
                                              ROOT / "tasks" / "perception.yaml")
    else:
        source = TruthObstacles(world.truth)
    cfg = CarryConfig(start_time=sc.carry.start_time, sag_gain=TEACHING_SAG_GAIN,
                      avoid_sag_gain=0.0)          # the teacher's settings, for its stage
    ctrl = CarryController(world.robot, stack, stage, cfg, obstacles=source,
                           admittance=AdmittanceController(AdmittanceGains()))
    return world, ctrl


@pytest.fixture(scope="session")
def recording(drawing, tmp_path_factory):
    """A 6 s carry recorded (the obstacle is nearest at 4-5 s) and its page."""
    from wbc.viz.feed import Watch
    from wbc.viz.record import Recorder

    world, ctrl = make_carry()
    rec = Recorder(drawing, title="test carry")
    Watch([rec]).attach(ctrl, world, label="test carry", kind="carry")
    ctrl.run(6.0)
    world.close()
    path = rec.save(tmp_path_factory.mktemp("replay") / "carry.html")
    return rec, path


@pytest.fixture(scope="session")
def chromium():
    from wbc.viz.browser import find_chromium

    exe = find_chromium()
    if exe is None:
        pytest.skip("chromium is not installed: run tools/browser-deps.sh (as root) for the "
                    "browser tests")
    return exe
