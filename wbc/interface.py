"""The interface between the controller and a robot: the simulated world or a real Baxter.

The controller sees only what a real Baxter setup gives (NOTES.md section 5:
"Baxter, force sensor at the EE (0.02 s sampling), Kinect"), and nothing else:

- joint positions and velocities of the controlled joints (:class:`JointState`);
- the latest sample of the force/torque sensor at the EE pad (:class:`WrenchSample`,
  50 Hz, with its own timestamp: between samples the controller holds the last
  one, and a sample that stops changing is a stale sensor);
- the latest depth-camera frame (:class:`DepthFrame`: image, intrinsics, camera
  pose, timestamp; 30 Hz);
- a clock (:class:`Clock`): the robot's time, and a way to wait for it;

and it sends joint position targets, optionally with a velocity feed-forward
(:meth:`RobotInterface.command`, Baxter's joint position mode).

Obstacles reach the controller through an :class:`ObstacleSource`: the closest
robot-obstacle pairs each tick and how fast the controller may move on what it
sees (``speed_scale``; a depth camera whose frames go stale lowers it).  The
perception pipeline (:class:`wbc.perception.source.PerceptionSource`) is one,
from the depth frames of this interface; the simulator's ground truth
(:class:`wbc.transport.sources.TruthObstacles`) is another, for evaluation.

:class:`RobotInterface` is a :class:`typing.Protocol`: the simulated world
(:class:`wbc.world.world.SimRobot`) implements it, and a ROS-connected Baxter
could implement it later with the same methods.  Ground truth that only a
simulator knows (robot-obstacle distances, box slip/drop/crush events, the
partner's push) is **not** part of this interface: it lives on the world's
evaluation object (:class:`wbc.world.world.GroundTruth`), for evaluation only.

Conventions (SI units throughout):

- Joint vectors are ordered as :attr:`RobotInterface.joint_names` (the
  controller model's order, ``right_s0 .. right_w2`` on Baxter).
- The F/T sensor frame is the EE frame named :attr:`RobotInterface.ft_frame`
  (``right_gripper`` on Baxter).  Its **z axis is the squeeze axis**: the EE
  pad's outward normal, pointing from the robot into the carried box, towards the
  partner.  :attr:`WrenchSample.force` is the force the environment (the box)
  exerts on the pad, in that frame: squeezing the box gives a negative ``f_z``,
  and :attr:`WrenchSample.squeeze` is ``-f_z`` (N, positive when squeezing).
  The torque is about the frame's origin.
- The depth image follows REP 118: float32 metres of depth along the optical
  axis (not ray length), NaN where the sensor gives no reading.  The camera pose
  is that of the *optical* frame (x right, y down, z forward, OpenCV's
  convention) in the world frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from wbc.robot.capsules import ClosestPair


@dataclass(frozen=True)
class JointState:
    """Measured joint state at time ``t`` (s): positions ``q`` (rad), velocities
    ``dq`` (rad/s), both ordered as ``names``."""

    t: float
    q: np.ndarray
    dq: np.ndarray
    names: tuple[str, ...]


@dataclass(frozen=True)
class WrenchSample:
    """One force/torque sensor sample.

    ``t`` is the time the sample was taken (s); ``seq`` counts samples from 0
    (a new sample has a new ``seq``); ``force`` (N) and ``torque`` (N m, about the
    frame origin) are the wrench the environment exerts on the EE pad, expressed
    in the sensor frame ``frame``, whose z axis is the squeeze axis (the pad's
    outward normal).  The sensor's own noise and bias are included, as on a real
    sensor: tare it before contact if the bias matters.
    """

    t: float
    seq: int
    force: np.ndarray
    torque: np.ndarray
    frame: str

    @property
    def squeeze(self) -> float:
        """Squeeze force along the squeeze axis (N): ``-force[2]``, positive when
        the pad pushes on the box."""
        return float(-self.force[2])


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of a depth image (pixels) and the sensor's valid range (m).

    Pixel ``(u, v)`` (column, row; ``(0, 0)`` the top-left pixel's centre) with
    depth ``z`` back-projects to ``x = (u - cx) z / fx``, ``y = (v - cy) z / fy``
    in the optical frame.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    z_min: float
    z_max: float

    @property
    def K(self) -> np.ndarray:
        """The 3x3 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class DepthFrame:
    """One depth-camera frame.

    ``depth`` is (height, width) float32 metres along the optical axis, NaN where
    there is no reading (out of range, shadow, dropout); ``pose`` is the 4x4
    homogeneous transform of the optical frame in the world frame
    (``p_world = pose[:3, :3] @ p_cam + pose[:3, 3]``); ``t`` is the exposure
    time (s), ``seq`` the frame number.
    """

    t: float
    seq: int
    depth: np.ndarray
    intrinsics: CameraIntrinsics
    pose: np.ndarray

    def points_camera(self, stride: int = 1) -> np.ndarray:
        """Valid pixels back-projected into the optical frame, (N, 3) in m."""
        return depth_to_points(self.depth, self.intrinsics, np.eye(4), stride)

    def points_world(self, stride: int = 1) -> np.ndarray:
        """Valid pixels as a world-frame point cloud, (N, 3) in m."""
        return depth_to_points(self.depth, self.intrinsics, self.pose, stride)


def depth_to_points(depth: np.ndarray, K: CameraIntrinsics, pose: np.ndarray,
                    stride: int = 1) -> np.ndarray:
    """Back-project the finite pixels of ``depth`` (every ``stride``-th row and
    column) and map them by ``pose`` (4x4): (N, 3) float64 points in m."""
    d = depth[::stride, ::stride]
    v, u = np.nonzero(np.isfinite(d))
    z = d[v, u].astype(np.float64)
    u = u * stride
    v = v * stride
    pc = np.empty((len(z), 3))
    pc[:, 0] = (u - K.cx) * z / K.fx
    pc[:, 1] = (v - K.cy) * z / K.fy
    pc[:, 2] = z
    return pc @ pose[:3, :3].T + pose[:3, 3]


@runtime_checkable
class Clock(Protocol):
    """The robot's clock (s)."""

    def now(self) -> float:
        """Current time (s)."""
        ...

    def sleep_until(self, t: float) -> None:
        """Block until the clock reads ``t``: a real robot sleeps; the simulated
        world integrates its physics up to ``t``."""
        ...


@runtime_checkable
class RobotInterface(Protocol):
    """What the controller may read from, and send to, a robot (see the module
    docstring).  Implemented by the simulated world; a ROS-connected Baxter
    would implement the same methods."""

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the controlled joints, in the order of every joint vector."""
        ...

    @property
    def ft_frame(self) -> str:
        """Name of the F/T sensor frame (an EE frame of the controller's model)."""
        ...

    @property
    def clock(self) -> Clock:
        """The robot's clock."""
        ...

    def joint_state(self) -> JointState:
        """Joint positions and velocities now."""
        ...

    def wrench(self) -> WrenchSample | None:
        """The latest F/T sample (None before the first one)."""
        ...

    def depth_frame(self) -> DepthFrame | None:
        """The latest depth frame that has arrived (None before the first one,
        or if the robot has no depth camera)."""
        ...

    def command(self, q_target: np.ndarray, dq_ff: np.ndarray | None = None) -> None:
        """Send joint position targets (rad), optionally with a velocity
        feed-forward (rad/s).  Targets are held until the next command; targets
        outside the joint limits are clipped to them; a non-finite value is an
        error (``ValueError``)."""
        ...


@runtime_checkable
class ObstacleSource(Protocol):
    """Where the controller gets the closest robot-obstacle pairs each tick
    (world frame, m; see the module docstring).

    The carry loop (:mod:`wbc.transport.loop`) calls :meth:`pairs` once a tick,
    then reads :attr:`speed_scale`.
    """

    def pairs(self, t: float, q: np.ndarray) -> Sequence[ClosestPair]:
        """The closest robot-obstacle pairs at time ``t`` (s) for the measured
        joint positions ``q`` (rad, ordered as :attr:`RobotInterface.joint_names`);
        empty when nothing is near."""
        ...

    @property
    def speed_scale(self) -> float:
        """How fast the controller may move on what the source sees, in [0, 1],
        read after :meth:`pairs`: 1 on fresh data; a source whose data go stale
        lowers it, and the loop slows its stage (and its command) by it, holding
        the arm still at 0."""
        ...
