"""Tasks: one module per task type, registered by name (:mod:`wbc.tasks.registry`).

Importing this package registers the built-in types; a user's own type
registers itself the same way (``@register_task("name", config=...)``).
"""

from wbc.config.task import TaskConfig
from wbc.tasks.base import Masked, Task, TickContext
from wbc.tasks.blend import Blend, beta, beta_from_pairs
from wbc.tasks.com import ComTask
from wbc.tasks.damping import DampingTask
from wbc.tasks.orientation import OrientationTask
from wbc.tasks.pose import PoseTask
from wbc.tasks.position import PositionTask
from wbc.tasks.posture import PostureTask
from wbc.tasks.registry import register_task, task_class, task_types, type_of
from wbc.tasks.relative import RelativePoseTask
from wbc.tasks.repulsion import RepulsionTask
from wbc.tasks.self_collision import SelfCollisionTask

__all__ = ["Blend", "ComTask", "DampingTask", "Masked", "OrientationTask", "PoseTask",
           "PositionTask", "PostureTask", "RelativePoseTask", "RepulsionTask",
           "SelfCollisionTask", "Task", "TaskConfig", "TickContext", "beta", "beta_from_pairs",
           "register_task", "task_class", "task_types", "type_of"]
