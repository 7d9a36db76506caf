"""Shared fixtures of the perception tests: the robot, the config, synthetic scenes.

Synthetic scenes (:mod:`wbc.perception.synthetic`) use the camera of
``scenarios/default.yaml`` (a Kinect at (2.2, -1.6, 0.55) m looking at the arm);
rendered-frame tests (test_rendered.py) use the simulated world itself.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wbc.perception import synthetic as syn
from wbc.perception.config import load_perception_config
from wbc.perception.pipeline import Perception

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "tasks" / "perception.yaml"
CAM_POS = (2.2, -1.6, 0.55)
CAM_TARGET = (0.55, -0.45, 0.2)
#: the grasp posture of scenarios/default.yaml (rad)
Q_GRASP = {"right_s0": -0.4604, "right_s1": 0.2730, "right_e0": 0.6451, "right_e1": 1.8352,
           "right_w0": 2.0572, "right_w1": 1.1557, "right_w2": 0.8251}


@pytest.fixture(scope="session")
def robot():
    from wbc.robot import load_robot

    return load_robot(ROOT / "robots" / "baxter.yaml")


@pytest.fixture(scope="session")
def config():
    return load_perception_config(CONFIG)


@pytest.fixture()
def perception(robot, config):
    return Perception(robot, config)


@pytest.fixture(scope="session")
def q_grasp(robot) -> np.ndarray:
    q = robot.neutral()
    for k, v in Q_GRASP.items():
        q[robot.joint_index[k]] = v
    return q


def camera(width: int = 320):
    K = syn.kinect(width, width * 3 // 4)
    return K, syn.look_at(CAM_POS, CAM_TARGET)


def robot_shapes(perc: Perception, q: np.ndarray, shrink: float = 0.005) -> list:
    """The whole robot (collision capsules and body capsules) at ``q``, drawn thinner."""
    sf = perc.self_filter
    sf.update(q)
    A, B, r = sf.body_capsules_world()
    return (syn.robot_capsules(sf.A, sf.B, sf.arm.radius, shrink)
            + syn.robot_capsules(A, B, r, shrink))


def scene_frame(perc: Perception, q: np.ndarray, shapes: list, width: int = 320,
                rng: np.random.Generator | None = None, *, with_robot: bool = True,
                sigma: float = 0.0015, dropout: float = 0.01, speckle: float = 0.0,
                t: float = 0.0, seq: int = 0):
    """A synthetic sensor frame of the robot at ``q`` plus ``shapes``."""
    K, pose = camera(width)
    allshapes = (robot_shapes(perc, q) if with_robot else []) + list(shapes)
    z = syn.render(K, pose, allshapes)
    d = syn.sensor(z, K, rng or np.random.default_rng(0), sigma=sigma, dropout=dropout,
                   speckle=speckle)
    return syn.frame(d, K, pose, t=t, seq=seq)


def random_q(robot, rng: np.random.Generator, shrink: float = 0.8) -> np.ndarray:
    lo, hi = robot.limits.q_min, robot.limits.q_max
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * shrink
    return mid + half * rng.uniform(-1.0, 1.0, size=robot.nv)


def elbow_ball(perception, q, gap, radius=0.05):
    """A sphere ``gap`` m from the right_upper_forearm capsule, its near side in view."""
    sf = perception.self_filter
    sf.update(q)
    k = sf.arm.links.index("right_upper_forearm")
    A, B, r = sf.A[k], sf.B[k], sf.arm.radius[k]
    cam = np.array([2.2, -1.6, 0.55])
    ax = (B - A) / np.linalg.norm(B - A)
    to_cam = cam - A
    n = to_cam - (to_cam @ ax) * ax
    n /= np.linalg.norm(n)
    side = np.cross(ax, n)
    # beside the arm, a little behind it: the ball's side facing the arm faces the camera
    d = np.cos(np.radians(30)) * side - np.sin(np.radians(30)) * n
    c = A + 0.3 * (B - A) + d * (r + gap + radius)
    return c, radius
