"""Schema of a robot description YAML (``robots/*.yaml``).

A robot description names a URDF, the controlled joints (``all``, or a list:
everything else is locked at ``locked_pose``), whether the root is a floating
base (a free-flyer joint, ``root_joint``: its 6 velocities are variables with
no limits), the frames of interest (``ee_frame``, and named ``frames``, both
optional), the recovery joints of (A22-A23), the reference posture,
velocity-limit overrides and the simplified collision model: capsules in link
frames (m) that cover the link meshes, used for the robot-obstacle distance of
(A19).

Joint values (``locked_pose``, ``reference_posture``) are one number for a
joint with one degree of freedom, in its own unit (rad, or m for a prismatic
joint; a continuous joint's angle too, not its (cos, sin) pair), or the
joint's ``nq`` configuration values for any other joint (a spherical joint's
quaternion x, y, z, w).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from wbc.config.base import Strict
from wbc.config.task import unique_names

#: a joint's value: one number (1-DOF joints), or its nq configuration values
JointValue = float | list[float]


class UrdfSource(Strict):
    """Where the URDF comes from: a file of an installed package, or a file path.

    ``package`` + ``path``: e.g. ``example-robot-data`` and
    ``robots/baxter_description/urdf/baxter.urdf``.  ``file``: a path, relative
    to the robot YAML.  ``package://`` mesh URIs resolve against ``mesh_dirs``
    (relative to the package data root, default ``..``: the folder holding it).
    """

    package: str | None = None
    path: str | None = None
    file: str | None = None
    mesh_dirs: list[str] = Field(default_factory=lambda: [".."])

    @model_validator(mode="after")
    def _one_source(self) -> UrdfSource:
        if (self.file is None) == (self.package is None):
            raise ValueError("give either 'file' or 'package' with 'path'")
        if self.package is not None and self.path is None:
            raise ValueError("'package' needs 'path' (the URDF inside the package)")
        return self


class Capsule(Strict):
    """A capsule in a link frame: segment ``a``-``b`` (m), radius (m)."""

    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float = Field(gt=0.0, lt=1.0)


class RobotConfig(Strict):
    """A robot description: see the module docstring."""

    name: str
    urdf: UrdfSource
    controlled_joints: Annotated[list[str], Field(min_length=1)] | Literal["all"]
    #: the root is a free-flyer (``root_joint``), always controlled, never limited
    floating_base: bool = False
    #: the EE frame (the carry's hand; the ``ee`` alias of the frames), if any
    ee_frame: str | None = None
    #: named frames of interest: name -> URDF frame (tasks may use either)
    frames: dict[str, str] = Field(default_factory=dict)
    locked_pose: dict[str, JointValue] = Field(default_factory=dict)
    recovery_joints: list[str] = Field(default_factory=list)
    reference_posture: dict[str, JointValue] = Field(default_factory=dict)
    velocity_limits: dict[str, float] = Field(default_factory=dict)
    #: the joint position servos' stiffness ``Kp`` by joint (N m/rad), where the robot
    #: publishes it: the carry's self-motion lead uses it (:mod:`wbc.control.servo_lead`)
    position_gains: dict[str, float] = Field(default_factory=dict)
    collision: dict[str, list[Capsule]] = Field(default_factory=dict)
    #: set by the loader: the folder of the YAML file, for relative paths
    base_dir: Path | None = Field(default=None, exclude=True)

    @field_validator("velocity_limits")
    @classmethod
    def _positive(cls, v: dict[str, float]) -> dict[str, float]:
        for k, x in v.items():
            if not x > 0:
                raise ValueError(f"velocity limit of '{k}' must be > 0 rad/s, got {x}")
        return v

    @field_validator("position_gains")
    @classmethod
    def _positive_gains(cls, v: dict[str, float]) -> dict[str, float]:
        for k, x in v.items():
            if not (x > 0 and x < float("inf")):
                raise ValueError(f"position gain of '{k}' must be finite and > 0 N m/rad, "
                                 f"got {x}")
        return v

    _unique = field_validator("controlled_joints", "recovery_joints")(unique_names)
