"""Fixtures for the world's tests: scenario builders and a small EE tracker.

The tracker stands in for the controller (issue 5's job): closed-loop EE
tracking on the controller's pinocchio model, command integrated
(``theta_d += q' dt``) and sent with its velocity feed-forward, joint centring
in the null space.  It only uses the controller interface.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / "scenarios" / "default.yaml"


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


@pytest.fixture(scope="session")
def default_dict() -> dict[str, Any]:
    return yaml.safe_load(DEFAULT.read_text())


@pytest.fixture()
def make_world(default_dict) -> Callable[..., Any]:
    """``make_world(camera_on=False, visual_meshes=None, **overrides)``: a World
    from the default scenario with ``overrides`` merged in (dicts merge, other
    values replace); obstacles off unless given, the camera off unless
    ``camera_on``."""
    from wbc.world.scenario import scenario_from_dict
    from wbc.world.world import World

    made = []

    def make(camera_on: bool = False, visual_meshes: bool | None = None, **over: Any):
        data = _merge(default_dict, {"obstacles": []})
        data = _merge(data, over)
        data.setdefault("camera", {})["enabled"] = camera_on
        w = World(scenario_from_dict(data, source=DEFAULT), visual_meshes=visual_meshes)
        made.append(w)
        return w

    yield make
    for w in made:
        w.close()


def min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


class EETracker:
    """Moves the EE by ``disp`` (m, world) on a minimum-jerk profile from ``t0``
    over ``T`` s, orientation held, through the controller interface only."""

    def __init__(self, world, disp, t0: float, T: float, gain: float = 20.0) -> None:
        self.robot = world.robot
        from wbc.robot import load_robot

        self.rm = load_robot(world.scenario.robot_path())
        q = self.robot.joint_state().q
        self.rm.update(q)
        self.M0 = self.rm.ee_pose().copy()
        self.disp, self.t0, self.T, self.K = np.asarray(disp, float), t0, T, gain
        self.q_cmd = q.copy()
        lo, hi = self.rm.limits.q_min, self.rm.limits.q_max
        self.mid, self.half = (lo + hi) / 2, (hi - lo) / 2

    def target(self, t: float) -> np.ndarray:
        return self.M0.translation + self.disp * min_jerk((t - self.t0) / self.T)

    def step(self, t: float, dt: float) -> None:
        js = self.robot.joint_state()
        rm = self.rm
        rm.update(js.q)
        M = rm.ee_pose()
        v = (self.target(t + dt) - self.target(t)) / dt
        e = np.r_[self.target(t + dt) - M.translation, pin.log3(self.M0.rotation @ M.rotation.T)]
        J = rm.frame_jacobian(rm.ee_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        Jp = np.linalg.pinv(J)
        dq = Jp @ (np.r_[v, 0, 0, 0] + self.K * e)
        dq += (np.eye(rm.nv) - Jp @ J) @ (-(js.q - self.mid) / self.half ** 2)
        self.q_cmd = self.q_cmd + dq * dt
        self.robot.command(self.q_cmd, dq)

    def run(self, until: float, dt: float = 0.01, each: Callable[[float], None] | None = None
            ) -> None:
        t = self.robot.clock.now()
        while t < until - 1e-9:
            self.step(t, dt)
            t += dt
            self.robot.clock.sleep_until(t)
            if each is not None:
                each(t)


@pytest.fixture()
def tracker() -> type[EETracker]:
    return EETracker
