"""Posture of named joints: the recovery task of (A22-A23), on any joints.

``q'_j = K_r (θ_ref,j - θ_j)`` for the joints ``j`` of the task (on Baxter's
right arm S1, E1, W1: ``right_s1, right_e1, right_w1``).  ``J_r`` is the row
selection of those joints' velocities (3 x 7 there), rad and rad/s.

Any joint pinocchio builds: the error is ``θ_ref ⊖ θ`` (``pin.difference``,
the shortest way round for a continuous joint, a twist for a free-flyer) and
the Jacobian its exact derivative ``-∂(θ_ref ⊖ θ)/∂θ`` (``pin.dDifference``),
which is the plain selection for 1-DOF joints.  ``reference`` holds the
joints' configuration values (a continuous joint's (cos, sin) pair; the YAML
gives its angle).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Annotated, Literal

import numpy as np
import pinocchio as pin
from pydantic import Field, field_validator

from wbc.config.task import NonNegative, TaskConfig, unique_names
from wbc.errors import ConfigError
from wbc.robot.model import RobotModel
from wbc.tasks.base import Task, TickContext, joint_infos, selection
from wbc.tasks.registry import register_task


class PostureTaskConfig(TaskConfig):
    """``type: posture``.  ``joints`` (default the robot's ``recovery_joints``;
    ``all``: every controlled joint but a floating base), ``gain`` ``K_r``
    (1/s, one value or one per joint), ``reference``
    (joint -> value: rad or m, a continuous joint's angle, or a joint's nq
    values; default the robot's reference posture)."""

    type: Literal["posture"] = "posture"
    joints: Annotated[list[str], Field(min_length=1)] | Literal["all"] | None = None
    gain: NonNegative | list[NonNegative] = 1.0
    reference: dict[str, float | list[float]] | None = None

    _unique = field_validator("joints")(unique_names)


@register_task("posture", config=PostureTaskConfig)
class PostureTask(Task):
    """Drive some joints to reference values: ``S q' = K_r (q_ref ⊖ q)_S``.

    Args:
        joints: joint names (default: the robot's ``recovery_joints``), or
            ``"all"``: every controlled joint but a floating base (as in YAML).
        gain: ``K_r`` (1/s), scalar or one per joint.
        reference: the joints' configuration values (``nq`` per joint: the
            angles for revolute joints; default: the robot's ``reference_posture``).
    """

    def __init__(self, robot: RobotModel, joints: Sequence[str] | str | None = None,
                 gain: float | Sequence[float] = 1.0, reference: Sequence[float] | None = None,
                 name: str = "posture") -> None:
        self.name = name
        if isinstance(joints, str):           # one name would be split into its letters
            if joints != "all":
                raise ConfigError(f"joints: a list of joint names or 'all', got {joints!r}",
                                  field="joints", value=joints, has_value=True)
            joints = [j for j in robot.joint_names if j != robot.floating_joint]
        names = list(joints) if joints is not None else list(robot.config.recovery_joints)
        if not names:
            raise ConfigError("no joints given and the robot has no recovery_joints",
                              field="joints", value=joints, has_value=True)
        self.joints = names
        info = joint_infos(robot, names)
        #: velocity indices of the joints' degrees of freedom
        self.index = np.array([i.idx_v + k for i in info for k in range(i.nv)], dtype=int)
        #: configuration indices of the joints
        self.q_index = np.array([i.idx_q + k for i in info for k in range(i.nq)], dtype=int)
        g = np.asarray(gain, dtype=float)
        g = np.broadcast_to(g, (len(names),)) if g.ndim == 0 or g.size == 1 else g
        if g.shape != (len(names),):
            raise ConfigError(f"gain needs 1 or {len(names)} values (one per joint)",
                              field="gain", value=np.asarray(gain).tolist())
        self.gain = np.repeat(g, [i.nv for i in info]).astype(float)
        self.reference = (np.asarray(reference, dtype=float) if reference is not None
                          else robot.q_ref[self.q_index].copy())
        if self.reference.shape != self.q_index.shape:
            raise ValueError(f"reference needs {self.q_index.size} configuration values, got "
                             f"{self.reference.size}")
        self._plain = all(i.nq == 1 and i.nv == 1 for i in info)
        self._model = robot.model
        self._S = selection(self.index, robot.nv)
        #: ``J_r^T J_r``: the Jacobian is constant, so is its Gram matrix (1-DOF joints)
        self.gram = self._S.T @ self._S if self._plain else None

    def set_reference_configuration(self, q: np.ndarray) -> None:
        """``θ_ref`` from the configuration ``q`` (all controlled joints)."""
        self.reference = np.asarray(q, dtype=float)[self.q_index].copy()

    def _full_reference(self, q: np.ndarray) -> np.ndarray:
        qr = np.array(q, dtype=float, copy=True)
        qr[self.q_index] = self.reference
        return qr

    def compute_error(self, robot: RobotModel, ctx: TickContext | None = None) -> np.ndarray:
        """``Δθ_r = θ_ref ⊖ θ`` of the task's joints (rad, m)."""
        if self._plain:
            return self.reference - robot.q[self.index if robot.euclidean else self.q_index]
        q = robot.q
        return pin.difference(self._model, q, self._full_reference(q))[self.index]

    def compute_jacobian(self, robot: RobotModel, ctx: TickContext | None = None) -> np.ndarray:
        """``J_r``: the selection of the joints' velocities (1-DOF joints), else
        ``-∂(θ_ref ⊖ θ)/∂θ``."""
        if self._plain:
            return self._S
        q = robot.q
        return -pin.dDifference(self._model, q, self._full_reference(q), pin.ARG0)[self.index]

    def compute_rows(self, robot: RobotModel, ctx: TickContext | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """(A23): ``J_r q' = K_r Δθ_r``."""
        if self._plain:
            q = robot.q
            return self._S, self.gain * (self.reference - q[self.index if robot.euclidean
                                                            else self.q_index])
        return self.compute_jacobian(robot, ctx), self.gain * self.compute_error(robot, ctx)

    @classmethod
    def from_config(cls, config: PostureTaskConfig, robot: RobotModel) -> PostureTask:
        joints = config.joints if config.joints is not None else robot.config.recovery_joints
        task = cls(robot, joints, gain=config.gain)
        if config.reference is not None:
            task.reference = _reference_values(robot, task, config.reference)
        return task


def _reference_values(robot: RobotModel, task: PostureTask,
                      given: Mapping[str, float | list[float]]) -> np.ndarray:
    """The task's reference configuration values, the YAML's joints changed."""
    ref = robot.q_ref.copy()
    ref[task.q_index] = task.reference
    for jn, v in given.items():
        if jn not in task.joints:
            raise ConfigError("reference for a joint the task does not drive",
                              field=f"reference.{jn}", value=jn)
        info = robot.joints[jn]
        ref[info.idx_q:info.idx_q + info.nq] = robot.joint_configuration(jn, v, f"reference.{jn}")
    return ref[task.q_index]
