"""The paper's tasks as QP tasks, one module each."""

from wbc.tasks.base import Task, TickContext
from wbc.tasks.blend import beta, beta_from_pairs
from wbc.tasks.pose import PoseTask
from wbc.tasks.posture import PostureTask
from wbc.tasks.repulsion import RepulsionTask

__all__ = ["PoseTask", "PostureTask", "RepulsionTask", "Task", "TickContext", "beta",
           "beta_from_pairs"]
