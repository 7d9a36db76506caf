"""A task type of your own, in your own file: point an axis of a frame along a
world direction (placo's "axis align"), registered, then used from Python and
from a stack YAML, with no edit in ``wbc/``.

The task, in the sign convention of every wbc task (docs/core.md): the current
value is the frame's axis in the world, ``c = R a`` (``a`` in the frame), the
target the unit direction ``d``, the error ``e = d - c``; since ``c' = ω x c =
-[c]x J_ω q'``, the Jacobian is ``J = -[c]x J_ω`` (3 x nv, rank 2: turning about
``c`` changes nothing) and the rows ask ``J q' = K e``, so ``e' = -K e``.

The stack: level 1 the gripper's position and its z axis 30 degrees below the
horizontal; level 2 the S1/E1/W1 posture (A22-A23).  From a YAML (``type:
axis_align``) it gives the same commands to the bit; a bad value is a
``ConfigError`` naming file, field and value, as for wbc's own tasks.

Run:  python examples/user_defined_task.py [--view] [--steps N]
Test: --steps 250
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin
from _common import ROBOTS, Viewer, check, jacobian_gap, parser

import wbc


class AxisAlignConfig(wbc.TaskConfig):
    """``type: axis_align``: ``frame``, ``axis`` (in the frame), ``direction``
    (world), ``gain`` (1/s)."""

    type: Literal["axis_align"] = "axis_align"
    frame: str
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    direction: tuple[float, float, float]
    gain: float = 5.0


@wbc.register_task("axis_align", config=AxisAlignConfig)
class AxisAlignTask(wbc.Task):
    """``J q' = K (d - R a)``, ``J = -[R a]x J_ω`` (world-aligned; unitless, 1/s)."""

    def __init__(self, robot, frame, direction, axis=(0.0, 0.0, 1.0), gain=5.0,
                 name="axis_align"):
        self.name, self.frame_id, self.gain = name, robot.frame_id(frame), gain
        self.axis = np.asarray(axis, float) / np.linalg.norm(axis)
        self.direction = np.asarray(direction, float) / np.linalg.norm(direction)

    def current(self, robot):                           # the axis in the world
        return robot.frame_pose(self.frame_id).rotation @ self.axis

    def compute_error(self, robot, ctx=None):            # target - current
        return self.direction - self.current(robot)

    def compute_jacobian(self, robot, ctx=None):         # d(current)/dt = J q'
        J_w = pin.getFrameJacobian(robot.model, robot.data, self.frame_id,
                                   pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[3:]
        return -pin.skew(self.current(robot)) @ J_w

    def compute_rows(self, robot, ctx=None):             # J q' = K e
        return self.compute_jacobian(robot), self.gain * self.compute_error(robot)


DOWN_30 = [0.866025, 0.0, -0.5]       # forward, 30 degrees below the horizontal (world)
YAML = f"""
robot: {ROBOTS / "baxter.yaml"}
levels:
  - tasks:
      - {{type: position, name: reach, frame: right_gripper, target: [0.75, -0.45, 0.1]}}
      - {{type: axis_align, name: point, frame: right_gripper, direction: {DOWN_30}}}
  - tasks:
      - {{type: posture, joints: [right_s1, right_e1, right_w1]}}
constraints: [{{type: joint_position}}, {{type: joint_velocity}}]
"""


def main() -> None:
    args = parser(__doc__, steps=300).parse_args()
    robot = wbc.load_robot(ROBOTS / "baxter.yaml")
    point = AxisAlignTask(robot, "right_gripper", DOWN_30, name="point")
    reach = wbc.PositionTask(robot, "right_gripper", target=[0.75, -0.45, 0.1], name="reach")
    posture = wbc.PostureTask(robot, ["right_s1", "right_e1", "right_w1"])
    limits = [wbc.JointPositionLimit(robot), wbc.JointVelocityLimit(robot)]
    in_python = wbc.Stack(robot, [[reach, point], [posture]], limits=limits)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "stack.yaml"
        path.write_text(YAML)
        from_yaml = wbc.load_stack(path)
        path.write_text(YAML.replace("direction: [", "direction: [0.0, "))   # four numbers
        try:
            wbc.load_stack(path)
            refused = 0.0
        except wbc.ConfigError as exc:
            print(f"bad input: {exc}")
            refused = 1.0

    view = Viewer(robot, args.view)
    q_py = q_yaml = robot.neutral()
    differ = 0.0
    for _ in range(args.steps):
        a, b = in_python.step(q_py), from_yaml.step(q_yaml)
        assert a.ok and b.ok, (a.message, b.message)
        differ = max(differ, np.abs(a.q_dot - b.q_dot).max())
        q_py, q_yaml = a.q_target, b.q_target
        view.show(q_py, in_python.dt)

    fd_gap = jacobian_gap(point, robot, robot.neutral())   # the sign convention, checked
    robot.update(q_py)
    angle = np.arccos(np.clip(point.current(robot) @ point.direction, -1.0, 1.0))
    check("axis to direction angle", angle, "<", 1e-3, "rad")
    check("gripper position error", np.linalg.norm(reach.compute_error(robot)), "<", 1e-4, "m")
    check("Jacobian vs finite differences", fd_gap, "<", 1e-5)
    check("largest command difference, Python vs YAML", differ, "<=", 0.0, "rad/s")
    check("a four-number direction refused", refused, ">=", 1.0)


if __name__ == "__main__":
    main()
