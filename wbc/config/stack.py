"""Schema of a task stack YAML (``tasks/*.yaml``).

A stack names a robot description, the control period, priority levels of
weighted tasks, the hard constraints and the solver.  Weights are numbers
(>= 0) or the blend weights ``beta`` / ``1 - beta`` of (A28-A29); the β
thresholds are the repulsion task's ``L_min`` / ``L_max``.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from wbc.config.base import Strict

Weight = Annotated[float, Field(ge=0.0)] | Literal["beta", "1 - beta"]


def _norm_weight(v: object) -> object:
    if isinstance(v, str):
        s = v.replace(" ", "")
        if s == "beta":
            return "beta"
        if s == "1-beta":
            return "1 - beta"
        raise ValueError("weight must be a number >= 0, 'beta' or '1 - beta'")
    return v


class TaskBase(Strict):
    name: str | None = None
    weight: Weight = 1.0

    @field_validator("weight", mode="before")
    @classmethod
    def _w(cls, v: object) -> object:
        return _norm_weight(v)


class PoseTaskConfig(TaskBase):
    """(A17-A18) EE pose task; ``frame`` defaults to the robot's EE frame."""

    type: Literal["pose"]
    frame: str | None = None
    gain: Annotated[float, Field(ge=0.0)] | list[Annotated[float, Field(ge=0.0)]] = 5.0

    @field_validator("gain")
    @classmethod
    def _six(cls, v: float | list[float]) -> float | list[float]:
        if isinstance(v, list) and len(v) != 6:
            raise ValueError(f"gain needs 1 or 6 values (1/s), got {len(v)}")
        return v


class RepulsionTaskConfig(TaskBase):
    """(A19-A21) repulsion from the closest robot-obstacle pairs (m, m/s, m/rad)."""

    type: Literal["repulsion"]
    L_min: Annotated[float, Field(ge=0.0)] = 0.10
    L_max: Annotated[float, Field(gt=0.0)] = 0.30
    v_max: Annotated[float, Field(gt=0.0)] = 0.20
    mode: Literal["auto", "3d", "scalar"] = "auto"
    rank_threshold: Annotated[float, Field(gt=0.0)] = 1e-3
    links: list[str] | None = None
    per: Literal["link", "capsule"] = "link"

    @model_validator(mode="after")
    def _order(self) -> RepulsionTaskConfig:
        if not self.L_min < self.L_max:
            raise ValueError(f"L_min ({self.L_min} m) must be below L_max ({self.L_max} m)")
        return self


class PostureTaskConfig(TaskBase):
    """(A22-A23) posture recovery; joints default to the robot's recovery joints."""

    type: Literal["posture"]
    joints: list[str] | None = None
    gain: Annotated[float, Field(ge=0.0)] = 1.0
    reference: dict[str, float] | None = None


TaskConfig = Annotated[PoseTaskConfig | RepulsionTaskConfig | PostureTaskConfig,
                       Field(discriminator="type")]


class LevelConfig(Strict):
    name: str | None = None
    tasks: list[TaskConfig] = Field(min_length=1)


class JointPositionConfig(Strict):
    type: Literal["joint_position"]
    margin: Annotated[float, Field(ge=0.0)] = 0.0


class JointVelocityConfig(Strict):
    type: Literal["joint_velocity"]
    scale: Annotated[float, Field(gt=0.0, le=1.0)] = 1.0


class CollisionDamperConfig(Strict):
    type: Literal["collision_damper"]
    L_influence: Annotated[float, Field(gt=0.0)] = 0.25
    L_security: Annotated[float, Field(ge=0.0)] = 0.05
    xi: Annotated[float, Field(gt=0.0)] = 0.5

    @model_validator(mode="after")
    def _order(self) -> CollisionDamperConfig:
        if not self.L_security < self.L_influence:
            raise ValueError(f"L_security ({self.L_security} m) must be below "
                             f"L_influence ({self.L_influence} m)")
        return self


class JointAccelerationConfig(Strict):
    """``|q'_k - q'_{k-1}| <= a_max dt`` (:mod:`wbc.limits.joint_acceleration`):
    ``a_max`` rad/s^2, one value or one per controlled joint (a mapping naming
    every one); ``braking``: also keep every joint able to stop before its
    position limit at ``a_max``."""

    type: Literal["joint_acceleration"]
    a_max: float | dict[str, float]
    braking: bool = True

    @field_validator("a_max")
    @classmethod
    def _positive(cls, v: float | dict[str, float]) -> float | dict[str, float]:
        if not isinstance(v, dict) and not (math.isfinite(v) and v > 0):
            raise ValueError(f"a_max must be finite and greater than 0 rad/s^2, got {v}")
        return v   # per joint: checked with the robot's joint names (wbc.stack)


ConstraintConfig = Annotated[JointPositionConfig | JointVelocityConfig | CollisionDamperConfig
                             | JointAccelerationConfig, Field(discriminator="type")]


class SolverConfig(Strict):
    """``backend``: ``proxsuite`` or a qpsolvers solver name (``osqp``, ``daqp``, ...).
    ``engine``: ``python`` (the reference) or ``native`` (the compiled tick of
    :mod:`wbc.native`: the same command in one C++ call; proxsuite only)."""

    backend: str = "proxsuite"
    engine: Literal["python", "native"] = "python"
    regularization: Annotated[float, Field(gt=0.0)] = 1e-10
    min_norm: Literal["auto", "always", "never"] = "auto"
    settings: dict[str, float | int | bool] = Field(default_factory=dict)


class StackConfig(Strict):
    """A task stack: see the module docstring.  ``robot`` is relative to the stack file."""

    robot: str
    dt: Annotated[float, Field(gt=0.0, le=1.0)] = 0.01
    levels: list[LevelConfig] = Field(min_length=1)
    constraints: list[ConstraintConfig] = Field(default_factory=list)
    solver: SolverConfig = Field(default_factory=SolverConfig)
