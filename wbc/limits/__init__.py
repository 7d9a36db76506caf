"""Hard constraints of every QP level, kept apart from the tasks.

A limit contributes box bounds ``lb <= q' <= ub`` and/or inequality rows
``l <= C q' <= u`` on the joint velocities (rad/s).
"""

from wbc.limits.base import Limit
from wbc.limits.collision_damper import CollisionDamper
from wbc.limits.joint_acceleration import JointAccelerationLimit
from wbc.limits.joint_position import JointPositionLimit
from wbc.limits.joint_velocity import JointVelocityLimit

__all__ = ["CollisionDamper", "JointAccelerationLimit", "JointPositionLimit",
           "JointVelocityLimit", "Limit"]
