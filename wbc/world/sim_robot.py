"""The simulated robot as the controller sees it: :class:`wbc.interface.RobotInterface`.

NOTES.md section 5: the controller does not own the world.  :class:`SimRobot`
is its only view of a :class:`wbc.world.world.World`: joint state (with the
encoders' noise), the latest F/T sample, the latest depth frame, the clock and
joint position commands (Baxter's position mode with velocity feed-forward,
:mod:`wbc.world.servo`), and nothing more (``tests/world/test_interface.py``
checks it).  Time advances only through ``clock.sleep_until(t)``.

Frames: world = the robot's URDF root; the F/T sample is in the EE frame.
Units: SI.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from wbc.interface import DepthFrame, JointState, WrenchSample
from wbc.world.camera import DepthCamera
from wbc.world.sensors import FTSensor
from wbc.world.servo import JointServo


class Simulation(Protocol):
    """What the controller's view reads of the world (:class:`wbc.world.world.World`)."""

    servo: JointServo
    ft: FTSensor
    camera: DepthCamera | None

    @property
    def time(self) -> float: ...

    @property
    def step_index(self) -> int: ...

    def step_until(self, t: float) -> None: ...


class SimClock:
    """The world's clock: :class:`wbc.interface.Clock`."""

    def __init__(self, world: Simulation) -> None:
        self._world = world

    def now(self) -> float:
        return self._world.time

    def sleep_until(self, t: float) -> None:
        self._world.step_until(t)


class SimRobot:
    """The simulated Baxter as the controller sees it: implements
    :class:`wbc.interface.RobotInterface` and nothing else."""

    def __init__(self, world: Simulation) -> None:
        self._world = world
        self._clock = SimClock(world)
        self._names = tuple(world.servo.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self._names

    @property
    def ft_frame(self) -> str:
        return self._world.ft.frame

    @property
    def clock(self) -> SimClock:
        return self._clock

    def joint_state(self) -> JointState:
        q, dq = self._world.servo.measured()
        return JointState(t=self._world.time, q=q, dq=dq, names=self._names)

    def wrench(self) -> WrenchSample | None:
        return self._world.ft.latest

    def depth_frame(self) -> DepthFrame | None:
        cam = self._world.camera
        return cam.latest(self._world.time) if cam is not None else None

    def command(self, q_target: np.ndarray, dq_ff: np.ndarray | None = None) -> None:
        w = self._world
        w.servo.command(w.step_index, w.time, q_target, dq_ff)
