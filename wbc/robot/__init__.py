"""Robot models: kinematics on pinocchio and the simplified capsule collision model."""

from wbc.robot.capsules import CapsuleModel, ClosestPair
from wbc.robot.model import RobotModel, load_robot

__all__ = ["CapsuleModel", "ClosestPair", "RobotModel", "load_robot"]
