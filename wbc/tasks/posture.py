"""Posture recovery of named joints (A22-A23).

``q'_j = K_r (θ_ref,j - θ_j)`` for the joints ``j`` of the task (on Baxter's
right arm S1, E1, W1: ``right_s1, right_e1, right_w1``).  ``J_r`` is the row
selection of those joints (3 x 7), rad and rad/s.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from wbc.robot.model import RobotModel
from wbc.tasks.base import Task, TickContext


class PostureTask(Task):
    """Drive some joints to reference angles: ``S q' = K_r (q_ref - q)_S``.

    Args:
        joints: joint names (default: the robot's ``recovery_joints``).
        gain: ``K_r`` (1/s), scalar or one per joint.
        reference: reference angles (rad) for those joints (default: the robot's
            ``reference_posture``).
    """

    def __init__(self, robot: RobotModel, joints: Sequence[str] | None = None,
                 gain: float | Sequence[float] = 1.0, reference: Sequence[float] | None = None,
                 name: str = "posture") -> None:
        self.name = name
        names = list(joints) if joints is not None else list(robot.config.recovery_joints)
        if not names:
            raise ValueError("posture task: no joints (and the robot has no recovery_joints)")
        self.joints = names
        self.index = np.array([robot.joint_index[j] for j in names], dtype=int)
        self.gain = np.broadcast_to(np.asarray(gain, dtype=float), (len(names),)).copy()
        self.reference = (np.asarray(reference, dtype=float) if reference is not None
                          else robot.q_ref[self.index].copy())
        self._S = np.zeros((len(names), robot.nv))
        self._S[np.arange(len(names)), self.index] = 1.0
        #: ``J_r^T J_r``: the Jacobian is constant, so is its Gram matrix
        self.gram = self._S.T @ self._S

    def compute_error(self, robot: RobotModel, ctx: TickContext | None = None) -> np.ndarray:
        """``Δθ_r = θ_ref - θ`` (rad) of the task's joints."""
        return self.reference - robot.q[self.index]

    def compute_jacobian(self, robot: RobotModel, ctx: TickContext | None = None) -> np.ndarray:
        """``J_r``: the selection matrix of the task's joints."""
        return self._S

    def compute_rows(self, robot: RobotModel, ctx: TickContext | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """(A23): ``J_r q' = K_r Δθ_r``."""
        return self._S, self.gain * (self.reference - robot.q[self.index])
